//! Run-length connected components (8-connectivity), one class bit at a time.
//!
//! Rows arrive in order; each row's runs are bucketed per class, joined to the
//! previous row's runs of the same class by a two-pointer sweep, and merged with a
//! union-find whose root is always the earliest run. All buffers live in the struct
//! and are reused frame after frame.

use crate::classify::MAX_CLASSES;

/// One horizontal run of hits of one class: pixels `x0..=x1` of row `y`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Run {
    pub y: u32,
    pub x0: u32,
    pub x1: u32,
    pub class: u8,
}

impl Run {
    #[inline]
    pub fn len(&self) -> u32 {
        self.x1 - self.x0 + 1
    }
}

/// Statistics of one connected component (pixel centres, integer-exact sums).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Component {
    pub class: u8,
    pub count: u32,
    pub sum_x: f64,
    pub sum_y: f64,
    pub sum_xx: f64,
    pub sum_yy: f64,
    pub sum_xy: f64,
    pub x_min: u32,
    pub x_max: u32,
    pub y_min: u32,
    pub y_max: u32,
}

impl Component {
    pub fn width(&self) -> u32 {
        self.x_max - self.x_min + 1
    }
    pub fn height(&self) -> u32 {
        self.y_max - self.y_min + 1
    }
    pub fn mean(&self) -> (f64, f64) {
        let n = self.count as f64;
        (self.sum_x / n, self.sum_y / n)
    }
    /// Central second moments `(cxx, cyy, cxy)` of the pixel centres.
    pub fn central_moments(&self) -> (f64, f64, f64) {
        let n = self.count as f64;
        let (mx, my) = self.mean();
        (
            self.sum_xx / n - mx * mx,
            self.sum_yy / n - my * my,
            self.sum_xy / n - mx * my,
        )
    }
    /// Roundness `n / (4π λ₁)` (at most 1): λ₁ the larger second moment of the pixel
    /// centres plus 1/12 for the pixel area; 1 for a whole disc.
    pub fn roundness(&self) -> f64 {
        let (cxx, cyy, cxy) = self.central_moments();
        let lambda1 =
            0.5 * (cxx + cyy) + (0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy).sqrt() + 1.0 / 12.0;
        (self.count as f64 / (4.0 * std::f64::consts::PI * lambda1)).min(1.0)
    }
    /// Share of the bounding box covered by the component's pixels.
    pub fn fill(&self) -> f64 {
        self.count as f64 / (self.width() as f64 * self.height() as f64)
    }
}

/// Reusable labelling state (`Default`: empty, for swapping out of a struct only).
#[derive(Debug, Default)]
pub(crate) struct Labeller {
    pub runs: Vec<Run>,
    parent: Vec<u32>,
    /// Component index of each run (valid after [`Labeller::finish`]).
    pub comp_of_run: Vec<u32>,
    pub comps: Vec<Component>,
    /// Per class: runs of the previous row (global run indices).
    prev: Vec<Vec<u32>>,
    /// Per class: runs of the current row.
    cur: Vec<Vec<u32>>,
    open: [u32; MAX_CLASSES],
}

impl Labeller {
    pub fn new(width: usize, n_classes: usize, run_capacity: usize) -> Self {
        let row_cap = width / 2 + 1;
        Labeller {
            runs: Vec::with_capacity(run_capacity),
            parent: Vec::with_capacity(run_capacity),
            comp_of_run: Vec::with_capacity(run_capacity),
            comps: Vec::with_capacity(run_capacity / 4 + 16),
            prev: (0..n_classes)
                .map(|_| Vec::with_capacity(row_cap))
                .collect(),
            cur: (0..n_classes)
                .map(|_| Vec::with_capacity(row_cap))
                .collect(),
            open: [0; MAX_CLASSES],
        }
    }

    /// Forgets all runs (start of a region).
    pub fn clear(&mut self) {
        self.runs.clear();
        self.parent.clear();
        self.comp_of_run.clear();
        self.comps.clear();
        for v in self.prev.iter_mut().chain(self.cur.iter_mut()) {
            v.clear();
        }
    }

    /// Adds one row: `mask[i]` is the class mask of pixel `x0 + i` of row `y`.
    /// Consecutive calls must be for consecutive rows of one region.
    pub fn push_row(&mut self, y: u32, x0: u32, mask: &[u16]) {
        for v in self.cur.iter_mut() {
            v.clear();
        }
        let mut prev_m = 0u16;
        for (i, &m) in mask.iter().enumerate() {
            if m != prev_m {
                let x = x0 + i as u32;
                let mut changed = m ^ prev_m;
                while changed != 0 {
                    let c = changed.trailing_zeros() as usize;
                    changed &= changed - 1;
                    if m & (1 << c) != 0 {
                        self.open[c] = x;
                    } else {
                        self.emit(y, self.open[c], x - 1, c);
                    }
                }
                prev_m = m;
            }
        }
        let end = x0 + mask.len() as u32;
        let mut still = prev_m;
        while still != 0 {
            let c = still.trailing_zeros() as usize;
            still &= still - 1;
            self.emit(y, self.open[c], end - 1, c);
        }
        // Join with the previous row, class by class.
        for c in 0..self.cur.len() {
            let (prev, cur) = (&self.prev[c], &self.cur[c]);
            let (mut i, mut j) = (0usize, 0usize);
            while i < prev.len() && j < cur.len() {
                let a = self.runs[prev[i] as usize];
                let b = self.runs[cur[j] as usize];
                // 8-connectivity: overlap when a.x0 <= b.x1 + 1 and b.x0 <= a.x1 + 1.
                if a.x0 <= b.x1 + 1 && b.x0 <= a.x1 + 1 {
                    union(&mut self.parent, prev[i], cur[j]);
                }
                if a.x1 < b.x1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        std::mem::swap(&mut self.prev, &mut self.cur);
    }

    /// Labels afresh one window of cells, `w` wide, its top-left pixel `(x0, y0)`: the
    /// cells `is_set` admits are pixels of class bit `bit` (`row_mask` is scratch).
    pub fn label_window(
        &mut self,
        (x0, y0): (usize, usize),
        w: usize,
        cells: &[u8],
        is_set: impl Fn(u8) -> bool,
        bit: u16,
        row_mask: &mut Vec<u16>,
    ) {
        self.clear();
        row_mask.clear();
        row_mask.resize(w, 0);
        for (j, row) in cells.chunks_exact(w).enumerate() {
            let mut any = false;
            for (m, &c) in row_mask.iter_mut().zip(row) {
                let set = is_set(c);
                *m = if set { bit } else { 0 };
                any |= set;
            }
            if any {
                self.push_row((y0 + j) as u32, x0 as u32, row_mask);
            } else {
                self.break_rows();
            }
        }
        self.finish();
    }

    /// Marks the end of a gap: the next row pushed is not adjacent to the last one.
    pub fn break_rows(&mut self) {
        for v in self.prev.iter_mut() {
            v.clear();
        }
    }

    #[inline]
    fn emit(&mut self, y: u32, x0: u32, x1: u32, c: usize) {
        let idx = self.runs.len() as u32;
        self.runs.push(Run {
            y,
            x0,
            x1,
            class: c as u8,
        });
        self.parent.push(idx);
        if let Some(v) = self.cur.get_mut(c) {
            v.push(idx);
        }
    }

    /// Resolves labels and accumulates per-component statistics.
    pub fn finish(&mut self) {
        self.comps.clear();
        self.comp_of_run.clear();
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            let r = self.runs[i];
            let comp = if root == i {
                self.comps.push(Component {
                    class: r.class,
                    x_min: r.x0,
                    x_max: r.x1,
                    y_min: r.y,
                    y_max: r.y,
                    ..Component::default()
                });
                (self.comps.len() - 1) as u32
            } else {
                // root < i, so its component is already assigned.
                self.comp_of_run[root]
            };
            self.comp_of_run.push(comp);
            let k = &mut self.comps[comp as usize];
            let n = r.len() as f64;
            let (a, b, y) = (r.x0 as f64, r.x1 as f64, r.y as f64);
            let sx = n * (a + b) * 0.5;
            let sxx = s2(b) - s2(a - 1.0);
            k.count += r.len();
            k.sum_x += sx;
            k.sum_y += n * y;
            k.sum_xx += sxx;
            k.sum_yy += n * y * y;
            k.sum_xy += sx * y;
            k.x_min = k.x_min.min(r.x0);
            k.x_max = k.x_max.max(r.x1);
            k.y_min = k.y_min.min(r.y);
            k.y_max = k.y_max.max(r.y);
        }
    }
}

/// Σ_{k=0}^{n} k² (n ≥ −1).
#[inline]
fn s2(n: f64) -> f64 {
    n * (n + 1.0) * (2.0 * n + 1.0) / 6.0
}

#[inline]
fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let gp = parent[parent[i as usize] as usize];
        parent[i as usize] = gp;
        i = gp;
    }
    i
}

#[inline]
fn union(parent: &mut [u32], a: u32, b: u32) {
    let ra = find(parent, a);
    let rb = find(parent, b);
    if ra < rb {
        parent[rb as usize] = ra;
    } else if rb < ra {
        parent[ra as usize] = rb;
    }
}
