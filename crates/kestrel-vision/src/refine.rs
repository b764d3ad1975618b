//! Centre estimation of an accepted blob: the paper's robust centre of gravity, then a
//! sub-pixel soft (coverage-weighted) centroid seeded by it, and the limb check (an
//! edge-based circle fit that finds a hidden slice of the limb).

use crate::cc::Run;

/// `x.ceil()` for |x| < 2⁶³ without a libm call (the x86-64 baseline has no `roundsd`).
#[inline(always)]
pub(crate) fn fceil(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t < x { t + 1.0 } else { t }
}

/// `x.floor()` for |x| < 2⁶³ without a libm call.
#[inline(always)]
pub(crate) fn ffloor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// [`fceil`] as an integer (`x.ceil() as i64` for |x| < 2⁵³, as `fceil` then a cast).
#[inline(always)]
pub(crate) fn iceil(x: f64) -> i64 {
    let t = x as i64;
    t + i64::from((t as f64) < x)
}

/// [`ffloor`] as an integer (`x.floor() as i64` for |x| < 2⁵³).
#[inline(always)]
pub(crate) fn ifloor(x: f64) -> i64 {
    let t = x as i64;
    t - i64::from((t as f64) > x)
}

/// The pixels of one frame, for reading luma around a blob.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Src<'a> {
    pub data: &'a [u8],
    pub width: usize,
    pub height: usize,
    pub yuyv: bool,
}

impl Src<'_> {
    /// Luma of pixel (x, y), unrounded (RGB: exact BT.601 `0.299R + 0.587G + 0.114B`).
    #[inline]
    pub fn luma(&self, x: usize, y: usize) -> f64 {
        if self.yuyv {
            self.data[(y * self.width + x) * 2] as f64
        } else {
            let i = (y * self.width + x) * 3;
            let (r, g, b) = (
                self.data[i] as u32,
                self.data[i + 1] as u32,
                self.data[i + 2] as u32,
            );
            (299 * r + 587 * g + 114 * b) as f64 * 1e-3
        }
    }
}

/// The paper's robust centre of gravity (§III-A) of the hits in `runs` (all of one
/// component, in row order): only hits whose x and y both lie within `half_window_px`
/// of the medians of the hits' x and y enter the mean.
///
/// The row scan already sorts y; x is "presorted" within each run, so both medians come
/// from a difference-array histogram over the bounding box in O(runs + width + height)
/// without sorting any pixel list. `hist` is scratch space.
pub(crate) fn robust_cog<'r>(
    runs: impl Iterator<Item = &'r Run> + Clone,
    bbox: (u32, u32, u32, u32),
    count: u32,
    half_window_px: f64,
    hist: &mut Vec<i64>,
) -> Option<(f64, f64, u32)> {
    let (x_min, x_max, y_min, y_max) = bbox;
    let w = (x_max - x_min + 1) as usize;
    let h = (y_max - y_min + 1) as usize;
    hist.clear();
    hist.resize(w + 1 + h, 0);
    for r in runs.clone() {
        hist[(r.x0 - x_min) as usize] += 1;
        hist[(r.x1 - x_min) as usize + 1] -= 1;
        hist[w + 1 + (r.y - y_min) as usize] += r.len() as i64;
    }
    // Lower median: the ⌈n/2⌉-th smallest coordinate.
    let target = (count as i64 + 1) / 2;
    let median_of = |counts: &mut dyn Iterator<Item = i64>| -> Option<usize> {
        let mut acc = 0i64;
        for (i, c) in counts.enumerate() {
            acc += c;
            if acc >= target {
                return Some(i);
            }
        }
        None
    };
    let mut run_sum = 0i64;
    let mut xs = hist[..w].iter().map(|&d| {
        run_sum += d;
        run_sum
    });
    let mx = median_of(&mut xs)? as f64 + x_min as f64;
    let my = median_of(&mut hist[w + 1..].iter().copied())? as f64 + y_min as f64;
    let (lo_x, hi_x) = (mx - half_window_px, mx + half_window_px);
    let (mut n, mut sx, mut sy) = (0u32, 0.0f64, 0.0f64);
    for r in runs {
        let y = r.y as f64;
        if (y - my).abs() > half_window_px {
            continue;
        }
        let a = (r.x0 as f64).max(fceil(lo_x));
        let b = (r.x1 as f64).min(ffloor(hi_x));
        if b < a {
            continue;
        }
        let k = b - a + 1.0;
        n += k as u32;
        sx += k * (a + b) * 0.5;
        sy += k * y;
    }
    if n == 0 {
        return None;
    }
    Some((sx / n as f64, sy / n as f64, n))
}

/// Scratch for [`soft_centroid`]: per-channel samples of the background ring and of
/// the marker's core.
#[derive(Debug, Default)]
pub(crate) struct SoftScratch {
    /// Per-channel histograms of the background ring and of the core.
    ring: Hist3,
    core: Hist3,
    /// Coverage weights of the soft centroid's rows (see [`weigh_rows`]).
    weights: Vec<f32>,
    /// The rows of one soft-centroid pass: `(y, xa, xb)`.
    rows: Vec<(usize, usize, usize)>,
    /// The rows around the seed of [`soft_centroid`].
    spans: Vec<RowSpans>,
    /// Coverage patch of the limb check.
    patch: Vec<f32>,
    /// The edge fit's pixels.
    edge: EdgeSamples,
    /// Limb points and their fit state.
    pts: Vec<(f64, f64)>,
    res: Vec<f64>,
    /// The limb fit's per-point terms.
    kasa: Vec<KasaTerms>,
    /// Unit directions of the limb rays, `LIMB_RAYS_MAX` evenly spaced.
    dirs: Vec<(f64, f64)>,
    /// The background ring's pixels per octant (see [`SectorBg`]).
    sector_px: [Vec<[u8; 3]>; SECTORS],
}

impl SoftScratch {
    /// Allocates the histograms.
    pub fn new() -> Self {
        SoftScratch {
            ring: Hist3::new(),
            core: Hist3::new(),
            dirs: (0..LIMB_RAYS_MAX)
                .map(|i| {
                    let (s, c) =
                        (std::f64::consts::TAU * i as f64 / LIMB_RAYS_MAX as f64).sin_cos();
                    (c, s)
                })
                .collect(),
            ..SoftScratch::default()
        }
    }

    /// Reserves the soft centroid's and the limb check's buffers for blobs of window
    /// side up to `win` px.
    pub fn reserve(&mut self, win: usize) {
        self.weights.reserve((win + 2) * (win + ROW_GROUP + 2));
        self.rows.reserve(win + 2);
        self.spans.reserve(win + 4);
        self.patch.reserve(win * win);
        self.edge.reserve(win * win);
        self.pts.reserve(LIMB_RAYS_MAX);
        self.res.reserve(LIMB_RAYS_MAX);
        self.kasa.reserve(LIMB_RAYS_MAX);
    }
}

/// Pixel spans of one row around the soft centroid's seed: the disc reaching to the
/// outer edge of the background ring, the window and the core (inclusive ranges).
#[derive(Debug, Clone, Copy)]
struct RowSpans {
    y: usize,
    outer: (usize, usize),
    win: Option<(usize, usize)>,
    core: Option<(usize, usize)>,
}

/// Three 256-bin histograms of 8-bit channel values, with the range of the values
/// counted in each, so that a median scans only that range and [`Hist3::take_medians`]
/// clears only it (the bins are all 0 between uses: no pass over 3 × 256 bins per
/// blob). Pixels are counted alternately into two copies of the bins (summed by the
/// median): runs of equal values, as a flat background gives, would otherwise make
/// every increment wait for the one before.
#[derive(Debug, Clone)]
struct Hist3 {
    bins: Vec<u32>,
    lo: [u8; 3],
    hi: [u8; 3],
    n: u32,
}

/// Bins of one copy of a [`Hist3`].
const HIST_COPY: usize = 3 * 256;

impl Default for Hist3 {
    fn default() -> Self {
        Hist3::new()
    }
}

impl Hist3 {
    fn new() -> Self {
        Hist3 {
            bins: vec![0; 2 * HIST_COPY],
            lo: [u8::MAX; 3],
            hi: [0; 3],
            n: 0,
        }
    }

    /// Whether the bins are all 0 (the state between uses).
    fn is_clear(&self) -> bool {
        self.bins.len() == 2 * HIST_COPY
            && self.n == 0
            && self.lo == [u8::MAX; 3]
            && self.hi == [0; 3]
    }

    /// Counts channels `0..CH` of the pixels of `bytes` (`BPP` bytes a pixel, the
    /// channels first).
    #[inline(always)]
    fn push_bytes<const CH: usize, const BPP: usize>(&mut self, bytes: &[u8]) {
        let (px, _) = bytes.as_chunks::<BPP>();
        // A fixed-size view (every index below is in range) and the counters in locals
        // (the increments cannot alias them).
        let Some(bins) = self.bins.first_chunk_mut::<{ 2 * HIST_COPY }>() else {
            return;
        };
        let (mut lo, mut hi, mut n) = (self.lo, self.hi, self.n);
        for p in px {
            let copy = (n & 1) as usize * HIST_COPY;
            n += 1;
            for k in 0..CH {
                let v = p[k];
                bins[copy + 256 * k + v as usize] += 1;
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
        (self.lo, self.hi, self.n) = (lo, hi, n);
    }

    /// The lower medians (as [`hist_median`]) of channels `0..CH` (0 for the others,
    /// which were never counted: the YUYV colours' constant 0), or `None` when empty;
    /// clears the histogram either way.
    fn take_medians<const CH: usize>(&mut self) -> Option<[f64; 3]> {
        let n = self.n;
        let mut m = [0.0f64; 3];
        let mut found = n > 0;
        for k in 0..CH {
            let (lo, hi) = (self.lo[k] as usize, self.hi[k] as usize);
            if lo <= hi {
                let (a, b) = self.bins.split_at_mut(HIST_COPY);
                let (a, b) = (
                    &mut a[256 * k + lo..=256 * k + hi],
                    &mut b[256 * k + lo..=256 * k + hi],
                );
                match hist_median(a.iter().zip(b.iter()).map(|(x, y)| x + y), n) {
                    Some(v) => m[k] = v + lo as f64,
                    None => found = false,
                }
                a.fill(0);
                b.fill(0);
            }
        }
        self.lo = [u8::MAX; 3];
        self.hi = [0; 3];
        self.n = 0;
        found.then_some(m)
    }
}

/// Lower median (the ⌊n/2⌋-th smallest value, as `select_nth_unstable(n / 2)`) of the
/// `n` 8-bit values counted in `h` (bin counts from value 0 on, or from the smallest
/// value on, the result then relative to it), or `None` when it is empty.
fn hist_median(h: impl Iterator<Item = u32>, n: u32) -> Option<f64> {
    if n == 0 {
        return None;
    }
    let k = n / 2;
    let mut acc = 0u32;
    for (v, c) in h.enumerate() {
        acc += c;
        if acc > k {
            return Some(v as f64);
        }
    }
    None
}

/// Result of the soft centroid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Soft {
    pub u: f64,
    pub v: f64,
    /// Radius of the disc with the same soft area, pixels.
    pub radius: f64,
    /// Background colour and plateau − background (the coverage axis).
    pub bg: [f32; 3],
    pub dir: [f32; 3],
    /// Per-octant coverage axes when the background ring is not one colour (see
    /// [`SectorBg`]); `None`: `bg` and `dir` hold all around.
    pub sectors: Option<SectorBg>,
}

/// Octants of the background ring that [`SectorBg`] tells apart.
const SECTORS: usize = 8;

/// Fewest ring pixels an octant needs for its own median (fewer: the whole ring's).
const SECTOR_MIN_PX: usize = 3;

/// The background behind a ball that does not sit in front of one colour: a poster's
/// or a window's edge across it, a lit wall beside a dark one. A rim pixel blends the
/// ball with what lies directly behind it; with one background colour for the whole
/// window the rim in front of another colour projects off the line background →
/// plateau and weighs nothing, and the centre moves away from that side by up to
/// `4r/3π` (half a disc left out: 1.3 px on a ball of 3 px radius). So, when some
/// octant's median ring colour lies farther from the whole ring's than the
/// foreign-colour cut ([`FOREIGN_REL`]` · |m − b| + `[`FOREIGN_ABS_DN`]: from there on
/// the rim in front of it would weigh nothing), each pixel is measured on whichever of
/// two lines it lies nearer to: from the whole ring's background or from its octant's,
/// both to the same plateau ([`SectorBg::project`]). Nearer, the one line still
/// measures that rim (a little off), and an octant's median of a few pixels would only
/// add noise. Per pixel, not per octant: an octant's ring may hold a neighbour a few
/// pixels beyond the rim while the room lies right behind it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SectorBg {
    cu: f32,
    cv: f32,
    global: CovParams,
    params: [CovParams; SECTORS],
}

/// The octant (`0..8`, in the order of increasing angle from +x) of the offset
/// `(dx, dy)`.
#[inline(always)]
fn octant(dx: f32, dy: f32) -> usize {
    let (ax, ay) = (dx.abs(), dy.abs());
    match (dx >= 0.0, dy >= 0.0) {
        (true, true) => usize::from(ay > ax),
        (false, true) => 2 + usize::from(ax > ay),
        (false, false) => 4 + usize::from(ay > ax),
        (true, false) => 6 + usize::from(ax > ay),
    }
}

impl SectorBg {
    /// Colour `p` of the pixel at `(x, y)` as [`project`] gives it on the line it lies
    /// nearer to: from the whole ring's background or from its octant's. A rim pixel is
    /// a blend of the ball and whatever lies right behind it, which may be either (a
    /// poster's edge behind one side; a neighbour in the octant's ring but the room
    /// behind the rim).
    #[inline(always)]
    fn project(&self, p: [f32; 3], x: f32, y: f32) -> (f32, bool) {
        let own = &self.params[octant(x - self.cu, y - self.cv)];
        let (g, o) = (project(p, &self.global), project(p, own));
        let line = |(cov, off2): (f32, f32), cp: &CovParams| (cov, off2 <= cp.foreign2);
        if off_line(g.1, &self.global) <= off_line(o.1, own) {
            line(g, &self.global)
        } else {
            line(o, own)
        }
    }
}

/// How far a colour whose squared distance from the line `cp.bg → plateau` is `off2`
/// lies from it, as a share of the foreign-colour cut (squared; ≤ 1: on the line).
#[inline(always)]
fn off_line(off2: f32, cp: &CovParams) -> f32 {
    if cp.foreign2 <= 0.0 {
        return f32::INFINITY;
    }
    off2 / cp.foreign2
}

/// The octants' backgrounds of the ring `spans` (pixels farther than `√win2` from
/// `seed`; RGB images) and, when they are not one colour with `bg`, their coverage axes
/// towards `plateau` beside the whole ring's axis `cp` (see [`SectorBg`]). `px` is
/// scratch space, one list per octant.
fn sector_backgrounds(
    src: &Src<'_>,
    seed: (f64, f64),
    spans: &[RowSpans],
    win2: f64,
    (bg, plateau, cp): ([f64; 3], [f64; 3], &CovParams),
    px: &mut [Vec<[u8; 3]>; SECTORS],
) -> Option<SectorBg> {
    px.iter_mut().for_each(Vec::clear);
    let (cu, cv) = (seed.0 as f32, seed.1 as f32);
    let mut push = |x: usize, y: usize| {
        let k = octant(x as f32 - cu, y as f32 - cv);
        let i = y * src.width + x;
        px[k].push([src.data[3 * i], src.data[3 * i + 1], src.data[3 * i + 2]]);
    };
    for r in spans {
        let (a, b) = r.outer;
        let dy2 = (r.y as f64 - seed.1).powi(2);
        match r.win {
            Some((ia, ib)) => {
                (a..ia).chain(ib + 1..=b).for_each(|x| push(x, r.y));
            }
            None => (a..=b)
                .filter(|&x| (x as f64 - seed.0).powi(2) + dy2 > win2)
                .for_each(|x| push(x, r.y)),
        }
    }
    let dir = [0, 1, 2].map(|c| plateau[c] - bg[c]);
    let contrast = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    let cut = (FOREIGN_REL * contrast + FOREIGN_ABS_DN) as f32;
    let mut split = false;
    let mut medians = [[0.0f32; 3]; SECTORS];
    for (m, list) in medians.iter_mut().zip(px.iter_mut()) {
        for c in 0..3 {
            m[c] = if list.len() < SECTOR_MIN_PX {
                bg[c] as f32
            } else {
                // Reordering the list by one channel leaves the others' values as they
                // were, so each channel's median is selected in place.
                let n = list.len() / 2;
                f32::from(list.select_nth_unstable_by_key(n, |p| p[c]).1[c])
            };
        }
        let off = [0, 1, 2].map(|c| m[c] - bg[c] as f32);
        split |= off[0] * off[0] + off[1] * off[1] + off[2] * off[2] > cut * cut;
    }
    if !split {
        return None;
    }
    Some(SectorBg {
        cu,
        cv,
        global: *cp,
        params: medians.map(|m| cov_params(m, plateau)),
    })
}

/// Colour `p` on the axis `cp`: its coverage (unclamped) and its squared distance from
/// the line `cp.bg → plateau` (within the foreign-colour cut when `≤ cp.foreign2`).
#[inline(always)]
fn project(p: [f32; 3], cp: &CovParams) -> (f32, f32) {
    let d = [p[0] - cp.bg[0], p[1] - cp.bg[1], p[2] - cp.bg[2]];
    let dot = d[0] * cp.dir[0] + d[1] * cp.dir[1] + d[2] * cp.dir[2];
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    (dot * cp.inv_d2, dd - dot * dot * cp.inv_d2)
}

/// The coverage axis from background `bg` to `plateau`, with the foreign-colour cut
/// of [`soft_centroid`]; one that weighs every pixel 0 when the two do not differ.
fn cov_params(bg: [f32; 3], plateau: [f64; 3]) -> CovParams {
    let dir = [0, 1, 2].map(|c| plateau[c] as f32 - bg[c]);
    let d2 = dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2];
    if d2 <= 1.0 {
        return CovParams {
            bg,
            dir,
            inv_d2: 0.0,
            foreign2: -1.0,
        };
    }
    let foreign = FOREIGN_REL as f32 * d2.sqrt() + FOREIGN_ABS_DN as f32;
    CovParams {
        bg,
        dir,
        inv_d2: 1.0 / d2,
        foreign2: foreign * foreign,
    }
}

/// Largest radius of the core whose median colour is the plateau, px.
const CORE_MAX_PX: f64 = 3.0;

/// How far (px) the second pass may re-centre from the seed.
const RECENTRE_PX: f64 = 1.5;

/// Foreign-colour test of the soft centroid: a pixel whose colour lies farther than
/// `FOREIGN_REL · |m − b| + FOREIGN_ABS_DN` from the line background → plateau belongs
/// to something else (another marker's rim, a vehicle part) and gets no weight.
///
/// Derivation: along the line lie the marker's anti-aliased rim pixels
/// `b + c (m − b)`. Off it: sensor noise (σ ≤ 3.2 DN per channel at 255 DN:
/// √(1.5² + 0.03·255); two orthogonal dimensions, 4σ ≈ 13 DN → `FOREIGN_ABS_DN`) and
/// the limb darkening, which scales the rim's colour by ≥ 0.85 rather than mixing it
/// with the background: at most 0.15·|m| off the line, ≈ 0.1·|m − b| for the default
/// markers on a grey background. `FOREIGN_REL = 0.2` keeps both; a pixel of a
/// neighbouring marker of another colour (off the line by ≈ 0.8–1.4 |m − b| at full
/// coverage) is dropped from ≈ 25 % coverage on.
const FOREIGN_REL: f64 = 0.2;
/// See [`FOREIGN_REL`].
const FOREIGN_ABS_DN: f64 = 13.0;

impl Src<'_> {
    /// Colour of pixel `i = y · width + x`: RGB as `[R, G, B]`; YUYV as `[Y, 0, 0]` (its
    /// chroma is shared by pixel pairs, which would bias a centroid by up to ½ px at the
    /// pairs' edges).
    #[inline(always)]
    fn colour_at(&self, i: usize) -> [f32; 3] {
        if self.yuyv {
            [self.data[i * 2] as f32, 0.0, 0.0]
        } else {
            let i = i * 3;
            [
                self.data[i] as f32,
                self.data[i + 1] as f32,
                self.data[i + 2] as f32,
            ]
        }
    }

    /// Pixel range of row `y` within distance `r` of `(cu, cv)`, clipped to the image.
    #[inline(always)]
    fn disc_span(&self, cu: f64, cv: f64, r: f64, y: usize) -> Option<(usize, usize)> {
        let dy = y as f64 - cv;
        let s2 = r * r - dy * dy;
        if s2 < 0.0 {
            return None;
        }
        let s = s2.sqrt();
        // In integers: the same bounds as `fceil(cu − s).max(0)` and
        // `ffloor(cu + s).min(width − 1)`, without float max/min and casts.
        let lo = iceil(cu - s).max(0);
        let hi = ifloor(cu + s).min(self.width as i64 - 1);
        if hi < lo {
            return None;
        }
        Some((lo as usize, hi as usize))
    }

    /// Rows within distance `r` of `cv`, clipped to the image.
    #[inline(always)]
    fn disc_rows(&self, cv: f64, r: f64) -> std::ops::Range<usize> {
        let lo = iceil(cv - r).max(0);
        let hi = ifloor(cv + r).min(self.height as i64 - 1);
        if hi < lo {
            return 0..0;
        }
        lo as usize..hi as usize + 1
    }
}

/// Sub-pixel centre by a coverage-weighted ("soft membership") centroid.
///
/// An anti-aliased disc's pixels have colour `b + c·(m − b)` where `c` is the pixel's
/// coverage, `b` the background colour and `m` the marker's plateau. Projecting a
/// pixel's colour onto the line from `b` to `m`, `c = (p − b)·(m − b) / |m − b|²`,
/// gives its coverage, and the coverage-weighted mean of pixel centres is the disc's
/// centre up to noise (the quantisation of a binary mask disappears). Working in colour
/// rather than luma matters twice over: a blue marker is only ≈ 15 DN brighter than a
/// grey background in luma but ≈ 200 DN in its blue channel, and a dark vehicle part
/// or a neighbouring marker of another colour in the window is far off the line:
/// pixels off it by more than [`FOREIGN_REL`]` · |m − b| + `[`FOREIGN_ABS_DN`] get no
/// weight, instead of pulling the centroid (bright neighbour) or pushing it (a dark
/// part below the background level). `b` is the per-channel median of a 1.5-px ring
/// just outside a circular window of radius `r + pad` around the seed (local, and
/// robust to a neighbour or a boom covering less than half of it); `m` the per-channel
/// median of the core (`d ≤ 0.6 r`). Coverage is clamped to `[−0.1, 1]`, so noise adds
/// variance but no bias. A second pass, re-centred on the first result, runs when the
/// first moved by more than ¼ px.
pub(crate) fn soft_centroid(
    src: &Src<'_>,
    seed: (f64, f64),
    (radius, pad): (f64, f64),
    split_background: bool,
    s: &mut SoftScratch,
) -> Option<Soft> {
    if src.yuyv {
        soft_centroid_ch::<1>(src, seed, radius, pad, false, s)
    } else {
        soft_centroid_ch::<3>(src, seed, radius, pad, split_background, s)
    }
}

/// [`soft_centroid`] for colours with `CH` meaningful channels (RGB 3; YUYV 1: its
/// colours are `[Y, 0, 0]`, so the other two channels' medians are 0 and need no
/// histogram).
#[inline(always)]
fn soft_centroid_ch<const CH: usize>(
    src: &Src<'_>,
    seed: (f64, f64),
    radius: f64,
    pad: f64,
    split_background: bool,
    s: &mut SoftScratch,
) -> Option<Soft> {
    let win = radius + pad;
    let reach = win + 1.5;
    // Background (ring win < d ≤ reach) and plateau (core), once, around the seed.
    if !s.ring.is_clear() || !s.core.is_clear() || s.dirs.len() != LIMB_RAYS_MAX {
        *s = SoftScratch::new();
    }
    // The core: d ≤ 0.6 r, at most CORE_MAX_PX (≤ 29 px are plenty for a median).
    let core_r = (0.6 * radius).clamp(1.0, CORE_MAX_PX);
    let win2 = win * win;
    // Colour values are 8-bit integers (as f32), so they index the histograms exactly.
    let (ring, core) = (&mut s.ring, &mut s.core);
    // Pixels `a..=b` of row `y` into histogram `h`.
    let count = |h: &mut Hist3, y: usize, a: usize, b: usize| {
        let i = y * src.width;
        if src.yuyv {
            h.push_bytes::<CH, 2>(&src.data[2 * (i + a)..2 * (i + b + 1)]);
        } else {
            h.push_bytes::<CH, 3>(&src.data[3 * (i + a)..3 * (i + b + 1)]);
        }
    };
    // All spans first: the rows' square roots are independent and overlap.
    s.spans.clear();
    for y in src.disc_rows(seed.1, reach) {
        if let Some(outer) = src.disc_span(seed.0, seed.1, reach, y) {
            s.spans.push(RowSpans {
                y,
                outer,
                win: src.disc_span(seed.0, seed.1, win, y),
                core: src.disc_span(seed.0, seed.1, core_r, y),
            });
        }
    }
    for &RowSpans {
        y,
        outer: (a, b),
        win: win_span,
        core: core_span,
    } in &s.spans
    {
        let dy2 = (y as f64 - seed.1).powi(2);
        match win_span {
            Some((ia, ib)) => {
                if ia > a {
                    count(ring, y, a, ia - 1);
                }
                if ib < b {
                    count(ring, y, ib + 1, b);
                }
            }
            None => {
                for x in a..=b {
                    if (x as f64 - seed.0).powi(2) + dy2 > win2 {
                        count(ring, y, x, x);
                    }
                }
            }
        }
        if let Some((ca, cb)) = core_span {
            count(core, y, ca, cb);
        }
    }
    // Both histograms are cleared before either result is looked at.
    let (bg, plateau) = (ring.take_medians::<CH>(), core.take_medians::<CH>());
    let (bg, plateau) = (bg?, plateau?);
    let dir = [0, 1, 2].map(|k| plateau[k] - bg[k]);
    let d2 = dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2];
    if d2 <= 1.0 {
        return None;
    }
    let foreign = FOREIGN_REL * d2.sqrt() + FOREIGN_ABS_DN;
    let cp = CovParams {
        bg: [bg[0] as f32, bg[1] as f32, bg[2] as f32],
        dir: [dir[0] as f32, dir[1] as f32, dir[2] as f32],
        inv_d2: (1.0 / d2) as f32,
        foreign2: (foreign * foreign) as f32,
    };
    // RGB only: on YUYV's luma alone a pixel of the wrong octant's background cannot be
    // told from the rim (no foreign-colour test in one dimension), and per-octant axes
    // trade one bias for another (a blue ball on a green poster's edge, the scenes of
    // the test `split_background_centres_a_ball_on_a_poster_edge`: median 0.15 → 0.22 px).
    let sectors = if CH == 3 && split_background {
        sector_backgrounds(
            src,
            seed,
            &s.spans,
            win2,
            (bg, plateau, &cp),
            &mut s.sector_px,
        )
    } else {
        None
    };
    // YUYV: a pixel's weight depends on its luma alone, so one table of the 256 weights
    // (computed by the same expression) replaces the per-pixel arithmetic.
    let luma_w: Option<[f32; 256]> =
        (CH == 1).then(|| std::array::from_fn(|v| soft_weight([v as f32, 0.0, 0.0], &cp)));
    let (mut cu, mut cv) = seed;
    let mut out = None;
    for pass in 0..2 {
        if (cu - seed.0).abs() > RECENTRE_PX || (cv - seed.1).abs() > RECENTRE_PX {
            break;
        }
        s.rows.clear();
        if pass == 0 {
            // Around the seed: the window spans are the ring's inner ones (the same
            // calls), on the rows the window's own row range keeps.
            let rows = src.disc_rows(cv, win);
            s.rows.extend(s.spans.iter().filter_map(|r| match r.win {
                Some((xa, xb)) if rows.contains(&r.y) => Some((r.y, xa, xb)),
                _ => None,
            }));
        } else {
            for y in src.disc_rows(cv, win) {
                if let Some((xa, xb)) = src.disc_span(cu, cv, win, y) {
                    s.rows.push((y, xa, xb));
                }
            }
        }
        let (sw, sx, sy) = match &sectors {
            None => weigh_rows(src, &s.rows, &cp, luma_w.as_ref(), &mut s.weights),
            Some(sec) => weigh_rows_sectors(src, &s.rows, sec),
        };
        if sw <= 0.0 {
            return out;
        }
        let (nu, nv) = (sx / sw, sy / sw);
        out = Some(Soft {
            u: nu,
            v: nv,
            radius: (sw / std::f64::consts::PI).sqrt(),
            bg: cp.bg,
            dir: cp.dir,
            sectors,
        });
        // Re-centre only when the window was noticeably off: a window displaced by δ
        // biases the centroid only through the (median-subtracted, ≈ 0) background, so
        // below ¼ px a second pass changes nothing measurable (tested: same errors).
        if (nu - cu).abs() < 0.25 && (nv - cv).abs() < 0.25 {
            break;
        }
        cu = nu;
        cv = nv;
    }
    out
}

/// Weight of one pixel of colour `p` in the soft centroid: its coverage
/// `(p − b)·d / |d|²` clamped to `[−0.1, 1]`, or 0 when the colour lies farther than
/// the foreign-colour cut from the line `b → m` (see [`soft_centroid`]).
#[inline(always)]
fn soft_weight(p: [f32; 3], cp: &CovParams) -> f32 {
    let (bg, df) = (cp.bg, cp.dir);
    let q = [p[0] - bg[0], p[1] - bg[1], p[2] - bg[2]];
    let dot = q[0] * df[0] + q[1] * df[1] + q[2] * df[2];
    let qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
    // |q|² − (q·d)²/|d|²: squared distance from the line b → m; off it by more than
    // `foreign`, the pixel is something else and weighs 0.
    let keep = qq - dot * dot * cp.inv_d2 <= cp.foreign2;
    if keep {
        (dot * cp.inv_d2).clamp(-0.1, 1.0)
    } else {
        0.0
    }
}

/// Rows accumulated side by side by [`weigh_rows`] (its sums are written for 4).
const ROW_GROUP: usize = 4;

/// The weighted sums `(Σ w, Σ w x, Σ w y)` of the soft centroid over the pixel spans
/// `rows` (`(y, xa, xb)`, pixels `xa..=xb` of row `y`).
///
/// Each row's weights are summed in `f32` from left to right, `w` and `w·(x − xa)`,
/// and the row sums enter the `f64` totals in row order: the same operations in the
/// same order as one pixel after the other, so the result is bit-identical to that.
/// What changes is only that the weights of a few rows are computed first (into
/// `weights`, rows padded with −0.0, which leaves any `f32` sum unchanged), and then
/// [`ROW_GROUP`] rows are summed side by side: their sums are independent chains of
/// additions, which the processor overlaps instead of waiting on one.
fn weigh_rows(
    src: &Src<'_>,
    rows: &[(usize, usize, usize)],
    cp: &CovParams,
    luma_w: Option<&[f32; 256]>,
    weights: &mut Vec<f32>,
) -> (f64, f64, f64) {
    let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
    for group in rows.chunks(ROW_GROUP) {
        let stride = group
            .iter()
            .map(|&(_, xa, xb)| xb + 1 - xa)
            .max()
            .unwrap_or(1)
            .max(1);
        weights.clear();
        weights.resize(ROW_GROUP * stride, -0.0);
        for (&(y, xa, xb), wr) in group.iter().zip(weights.chunks_exact_mut(stride)) {
            let wr = &mut wr[..xb + 1 - xa];
            match luma_w {
                Some(lut) => {
                    let row = &src.data[(y * src.width + xa) * 2..(y * src.width + xb + 1) * 2];
                    for (w, p) in wr.iter_mut().zip(row.chunks_exact(2)) {
                        *w = lut[p[0] as usize];
                    }
                }
                None => {
                    let row = &src.data[(y * src.width + xa) * 3..(y * src.width + xb + 1) * 3];
                    let (px, _) = row.as_chunks::<3>();
                    for (w, p) in wr.iter_mut().zip(px) {
                        *w = soft_weight([p[0] as f32, p[1] as f32, p[2] as f32], cp);
                    }
                }
            }
        }
        let (mut rw, mut rx) = ([0.0f32; ROW_GROUP], [0.0f32; ROW_GROUP]);
        let (w0, rest) = weights.split_at(stride);
        let (w1, rest) = rest.split_at(stride);
        let (w2, w3) = rest.split_at(stride);
        // `x − xa` as f32, counted up (exact: integers far below 2²⁴).
        let mut fi = 0.0f32;
        for (((&a, &b), &c), &d) in w0.iter().zip(w1).zip(w2).zip(w3) {
            for (j, w) in [a, b, c, d].into_iter().enumerate() {
                rw[j] += w;
                rx[j] += w * fi;
            }
            fi += 1.0;
        }
        for (j, &(y, xa, _)) in group.iter().enumerate() {
            sw += rw[j] as f64;
            sx += rx[j] as f64 + rw[j] as f64 * xa as f64;
            sy += rw[j] as f64 * y as f64;
        }
    }
    (sw, sx, sy)
}

/// [`weigh_rows`] with each pixel on its octant's coverage axis (see [`SectorBg`]): the
/// rare case, summed pixel by pixel.
fn weigh_rows_sectors(
    src: &Src<'_>,
    rows: &[(usize, usize, usize)],
    sec: &SectorBg,
) -> (f64, f64, f64) {
    let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
    for &(y, xa, xb) in rows {
        for x in xa..=xb {
            let (c, keep) = sec.project(src.colour_at(y * src.width + x), x as f32, y as f32);
            let w = if keep {
                f64::from(c.clamp(-0.1, 1.0))
            } else {
                0.0
            };
            sw += w;
            sx += w * x as f64;
            sy += w * y as f64;
        }
    }
    (sw, sx, sy)
}

/// Half-width of the band of pixels around the soft centroid's circle that
/// [`edge_fit`] fits, px. A webcam's edge spreads over σ ≈ 0.9 px (the pixel's 1-px
/// box, σ 0.29; defocus 0.5; bilinear demosaicing and the 4:2:0 chroma up-sampling
/// ≈ 0.5 each, in quadrature), which the smoothstep matches (same slope at its middle as
/// a Gaussian edge: `¾/h = 1/(√(2π)·σ)`) with a half-width `h ≈ 1.9·σ ≈ 1.7` px; the
/// soft radius sits up to ≈ ½ px off the edge's (a glow adds to the soft area, a
/// clipped core does not). 2.5 px holds both, with room for the first step's shift.
const EDGE_FIT_BAND_PX: f64 = 2.5;
/// Half-width of the edge profile [`edge_fit`] starts from, px: a sharp edge
/// box-filtered by the pixel spans ±½ px, a webcam's ≈ ±1.7 px (see
/// [`EDGE_FIT_BAND_PX`]); 1.5 px is in between, and the Gauss–Newton steps adjust it.
const EDGE_FIT_HALF_WIDTH_PX: f64 = 1.5;
/// Narrowest and widest edge profile [`edge_fit`] may take, px: below ½ px (a sharp
/// edge's own box filter) the slope falls between the pixels of some rows and the
/// normal equations can become singular; beyond the band the fit sees no flat side.
const EDGE_FIT_HALF_WIDTH_RANGE_PX: (f64, f64) = (0.5, EDGE_FIT_BAND_PX);
/// Gauss–Newton steps of [`edge_fit`]. It starts from the soft centroid, within
/// ≈ 0.5 px of the answer (the soft centroid's p90 error on the webcam preset), on a
/// problem close to linear in the centre: each step cuts the centre's error by an order
/// of magnitude. Measured on the per-effect table: a third step moves the median
/// errors by ≤ 0.002 px, against ≈ 2–3 µs per 4 markers.
const EDGE_FIT_STEPS: usize = 2;
/// How far (px) the edge fit may move the centre from the soft centroid: the soft
/// centroid's own error on webcam images is ≤ 0.5 px in 9 of 10 markers and ≈ 1 px at
/// worst; more means the fit locked on something else and the soft centre is kept.
const EDGE_FIT_MAX_SHIFT_PX: f64 = 1.0;

/// The disc's centre by a least-squares fit of its edge: the pixels' coverage (as for
/// [`soft_centroid`], along the axis `s0.bg → s0.bg + s0.dir`; foreign colours left
/// out) within [`EDGE_FIT_BAND_PX`] of the soft centroid's circle, against a round
/// edge of radius `R` whose profile falls from 1 to 0 over `R ± h` as a cubic
/// smoothstep (`½ − ¾ u + ¼ u³`, `u = (ρ − R)/h`), by Gauss–Newton on `(u, v, R, h)`.
///
/// Why not the centroid itself: the centroid of pixel samples errs by what the image
/// holds at the multiples of the sampling frequency (aliasing). The disc's coverage,
/// box-filtered by the pixel, holds little there (the box's transfer function vanishes
/// at those frequencies), but a webcam delivers a nonlinear function of the coverage
/// (tone curve, clipping, glow, JPEG's rounding) whose steeper profile holds much more,
/// and the centroid carries all of it. The fit's estimating equations weigh only the
/// *residuals* from a round, symmetric profile, so a profile distorted the same way all
/// around the limb biases it only through what the model misses. Measured on Kestrel's
/// per-effect accuracy table (fully visible markers, median / p90 px, soft centroid →
/// fit): ideal camera 0.046 / 0.103 → 0.019 / 0.043, neutral webcam 0.053 / 0.157 →
/// 0.028 / 0.071, JPEG q80 0.091 / 0.40 → 0.068 / 0.22, the webcam preset 0.108 / 0.53
/// → 0.090 / 0.39. It does not undo a Bayer mosaic's aliasing of red and blue markers
/// (0.127 px either way): their colour reaches one photosite in four, a 2-px lattice,
/// and the demosaiced image no longer holds what lies between.
///
/// `None` (keep the soft centre) when too few pixels, a singular system, or a result
/// off the soft centre by more than [`EDGE_FIT_MAX_SHIFT_PX`] or with a radius outside
/// `[½, 1½]` of the soft one.
pub(crate) fn edge_fit(src: &Src<'_>, s0: &Soft, s: &mut SoftScratch) -> Option<EdgeFit> {
    let r0 = s0.radius;
    if !(r0.is_finite() && r0 > 1.0) {
        return None;
    }
    let d2 = s0.dir.iter().map(|d| d * d).sum::<f32>();
    if d2 <= 1.0 {
        return None;
    }
    let foreign = FOREIGN_REL as f32 * d2.sqrt() + FOREIGN_ABS_DN as f32;
    let cp = CovParams {
        bg: s0.bg,
        dir: s0.dir,
        inv_d2: 1.0 / d2,
        foreign2: foreign * foreign,
    };
    let (outer, inner) = (r0 + EDGE_FIT_BAND_PX, r0 - EDGE_FIT_BAND_PX);
    let e = &mut s.edge;
    e.clear();
    for y in src.disc_rows(s0.v, outer) {
        let Some((xa, xb)) = src.disc_span(s0.u, s0.v, outer, y) else {
            continue;
        };
        let dy = (y as f64 - s0.v) as f32;
        match (inner > 0.0)
            .then(|| src.disc_span(s0.u, s0.v, inner, y))
            .flatten()
        {
            Some((ia, ib)) => {
                e.push_row(src, &cp, y, (xa, ia.saturating_sub(1)), s0, dy, xa < ia);
                e.push_row(src, &cp, y, (ib + 1, xb), s0, dy, ib < xb);
            }
            None => e.push_row(src, &cp, y, (xa, xb), s0, dy, true),
        }
    }
    if e.len() < 16 {
        return None;
    }
    e.pad();
    // Parameters relative to the soft centre: (du, dv, R, h).
    let (mut du, mut dv, mut r, mut h) = (0.0f64, 0.0f64, r0, EDGE_FIT_HALF_WIDTH_PX);
    let mut last = None;
    for _ in 0..EDGE_FIT_STEPS {
        let a = e.normal_equations(du as f32, dv as f32, r as f32, (1.0 / h) as f32);
        let jtj = nalgebra::Matrix4::new(
            a[0], a[1], a[2], a[3], a[1], a[4], a[5], a[6], a[2], a[5], a[7], a[8], a[3], a[6],
            a[8], a[9],
        );
        let jtr = nalgebra::Vector4::new(a[10], a[11], a[12], a[13]);
        let chol = jtj.cholesky()?;
        let step = chol.solve(&(-jtr));
        du += step[0];
        dv += step[1];
        r += step[2];
        let (h_lo, h_hi) = EDGE_FIT_HALF_WIDTH_RANGE_PX;
        h = (h + step[3]).clamp(h_lo, h_hi);
        last = Some((chol, a[14], a[15]));
    }
    // The centre's covariance `s² (JᵀJ)⁻¹` (its u and v diagonal), `s²` the residual
    // variance on the profile with 4 parameters fitted; from the last step's equations
    // (the parameters of the last step's start: converged to ≪ σ).
    let sigma_px = last.and_then(|(chol, ss, n)| {
        let dof = n - 4.0;
        if dof <= 0.0 {
            return None;
        }
        let cu = chol.solve(&nalgebra::Vector4::new(1.0, 0.0, 0.0, 0.0))[0];
        let cv = chol.solve(&nalgebra::Vector4::new(0.0, 1.0, 0.0, 0.0))[1];
        let sigma = (0.5 * ss / dof * (cu + cv)).sqrt();
        sigma.is_finite().then_some(sigma)
    });
    let ok = du.is_finite()
        && dv.is_finite()
        && dist(du, dv) <= EDGE_FIT_MAX_SHIFT_PX
        && r >= 0.5 * r0
        && r <= 1.5 * r0;
    ok.then_some(EdgeFit {
        u: s0.u + du,
        v: s0.v + dv,
        sigma_px,
    })
}

/// The result of [`edge_fit`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct EdgeFit {
    pub u: f64,
    pub v: f64,
    /// Standard uncertainty of `u` and `v` (the RMS of the two), px, from the fit's
    /// residuals: `None` when there were no more pixels on the profile than parameters.
    pub sigma_px: Option<f64>,
}

/// Lanes of [`EdgeSamples::normal_equations`]: its sums are kept per lane, so the
/// processor runs that many pixels side by side.
const EDGE_LANES: usize = 4;

/// The pixels of [`edge_fit`], one array per quantity: offset `(x, y)` from the soft
/// centre, coverage `c` and weight `w` (1, or 0 for a foreign colour and for the padding
/// to whole lanes).
#[derive(Debug, Default)]
pub(crate) struct EdgeSamples {
    x: Vec<f32>,
    y: Vec<f32>,
    c: Vec<f32>,
    w: Vec<f32>,
}

impl EdgeSamples {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.c.clear();
        self.w.clear();
    }

    fn len(&self) -> usize {
        self.x.len()
    }

    fn reserve(&mut self, n: usize) {
        self.x.reserve(n);
        self.y.reserve(n);
        self.c.reserve(n);
        self.w.reserve(n);
    }

    /// Pixels `a..=b` of row `y` (when `any`), at offset `dy` and `x − s0.u`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn push_row(
        &mut self,
        src: &Src<'_>,
        cp: &CovParams,
        y: usize,
        (a, b): (usize, usize),
        s0: &Soft,
        dy: f32,
        any: bool,
    ) {
        if !any || b < a {
            return;
        }
        let i = y * src.width;
        let x0 = (a as f64 - s0.u) as f32;
        let n = b + 1 - a;
        let start = self.x.len();
        self.x.extend((0..n).map(|k| x0 + k as f32));
        self.y.resize(start + n, dy);
        self.c.resize(start + n, 0.0);
        self.w.resize(start + n, 1.0);
        let (c, w) = (&mut self.c[start..], &mut self.w[start..]);
        if let Some(sec) = &s0.sectors {
            // Each pixel on its octant's axis (the same arithmetic as below).
            for (k, (ck, wk)) in c.iter_mut().zip(w.iter_mut()).enumerate() {
                let x = a + k;
                let (cov, keep) = sec.project(src.colour_at(i + x), x as f32, y as f32);
                *ck = cov;
                *wk = if keep { 1.0 } else { 0.0 };
            }
            return;
        }
        if src.yuyv {
            // A YUYV colour is [Y, 0, 0]: never off the line, coverage from Y alone.
            let (b0, d0) = (cp.bg[0], cp.dir[0] * cp.inv_d2);
            let row = &src.data[2 * (i + a)..2 * (i + b + 1)];
            for (ck, p) in c.iter_mut().zip(row.chunks_exact(2)) {
                *ck = (p[0] as f32 - b0) * d0;
            }
        } else {
            let (px, _) = src.data[3 * (i + a)..3 * (i + b + 1)].as_chunks::<3>();
            let (bg, df) = (cp.bg, cp.dir);
            for ((ck, wk), p) in c.iter_mut().zip(w.iter_mut()).zip(px) {
                let q = [
                    p[0] as f32 - bg[0],
                    p[1] as f32 - bg[1],
                    p[2] as f32 - bg[2],
                ];
                let dot = q[0] * df[0] + q[1] * df[1] + q[2] * df[2];
                let qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
                let keep = qq - dot * dot * cp.inv_d2 <= cp.foreign2;
                *ck = dot * cp.inv_d2;
                *wk = if keep { 1.0 } else { 0.0 };
            }
        }
    }

    /// Pads to whole lanes with weight-0 samples.
    fn pad(&mut self) {
        while !self.x.len().is_multiple_of(EDGE_LANES) {
            self.x.push(0.0);
            self.y.push(0.0);
            self.c.push(0.0);
            self.w.push(0.0);
        }
    }

    /// The Gauss–Newton normal equations of [`edge_fit`] at `(du, dv, R, 1/h)`: the upper
    /// triangle of `JᵀJ` row by row (10) and `Jᵀr` (4), `r` = model − coverage; then the
    /// sum of `r²` over the pixels on the edge's profile (`|ρ − R| < h`, weight 1) and
    /// their count (for the residual variance). Sums in `f32` per lane (a few hundred
    /// terms of O(1): rounding far below the fit's noise), the lanes added in `f64`.
    fn normal_equations(&self, du: f32, dv: f32, r: f32, inv_h: f32) -> [f64; 16] {
        let mut acc = [[0.0f32; EDGE_LANES]; 16];
        let chunks = self
            .x
            .chunks_exact(EDGE_LANES)
            .zip(self.y.chunks_exact(EDGE_LANES))
            .zip(self.c.chunks_exact(EDGE_LANES))
            .zip(self.w.chunks_exact(EDGE_LANES));
        for (((xs, ys), cs), ws) in chunks {
            let (mut ex, mut ey, mut rho, mut t) = (
                [0.0f32; EDGE_LANES],
                [0.0; EDGE_LANES],
                [0.0; EDGE_LANES],
                [0.0; EDGE_LANES],
            );
            for l in 0..EDGE_LANES {
                ex[l] = xs[l] - du;
                ey[l] = ys[l] - dv;
                rho[l] = (ex[l] * ex[l] + ey[l] * ey[l]).sqrt().max(1e-6);
                // Off the profile (|t| ≥ 1) the model is flat, 0 or 1, and its slope is
                // 0: clamping t gives both without a branch (a branch on it would be
                // mispredicted on every other pixel of the band).
                t[l] = ((rho[l] - r) * inv_h).clamp(-1.0, 1.0);
            }
            // A chunk whose every lane is off the profile or weightless has g = 0 in
            // each lane (`−0.75 + 0.75·1` and `0·x` are exactly 0), so all its terms
            // are ±0 and leave the sums as they are (a sum of such terms from +0 is
            // never −0): skipped, bit for bit the same. Whole chunks only, so every
            // lane still adds its terms in the same order.
            let flat =
                (0..EDGE_LANES).fold(true, |a, l| a & ((ws[l] == 0.0) | (t[l].abs() >= 1.0)));
            if flat {
                continue;
            }
            for l in 0..EDGE_LANES {
                let (ex, ey, rho, t) = (ex[l], ey[l], rho[l], t[l]);
                let model = 0.5 - 0.75 * t + 0.25 * t * t * t;
                // d model / d rho (× the weight); d rho / d(du, dv) = −(ex, ey)/rho,
                // d / dR = −1, d t / d h = −t / h.
                let g = ws[l] * (-0.75 + 0.75 * t * t) * inv_h;
                let inv_rho = 1.0 / rho;
                let j = [-g * ex * inv_rho, -g * ey * inv_rho, -g, -g * t];
                let res = model - cs[l];
                acc[0][l] += j[0] * j[0];
                acc[1][l] += j[0] * j[1];
                acc[2][l] += j[0] * j[2];
                acc[3][l] += j[0] * j[3];
                acc[4][l] += j[1] * j[1];
                acc[5][l] += j[1] * j[2];
                acc[6][l] += j[1] * j[3];
                acc[7][l] += j[2] * j[2];
                acc[8][l] += j[2] * j[3];
                acc[9][l] += j[3] * j[3];
                acc[10][l] += j[0] * res;
                acc[11][l] += j[1] * res;
                acc[12][l] += j[2] * res;
                acc[13][l] += j[3] * res;
                // On the profile (the pixels that constrain the fit): |t| < 1.
                let on = if t.abs() < 1.0 { ws[l] } else { 0.0 };
                acc[14][l] += on * res * res;
                acc[15][l] += on;
            }
        }
        acc.map(|lanes| lanes.iter().map(|&v| f64::from(v)).sum())
    }
}

/// A circle fitted to a blob's limb, with how much of the limb is missing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LimbFit {
    pub cu: f64,
    pub cv: f64,
    pub r: f64,
    /// Rays whose edge lies inside the fitted circle (hidden limb).
    pub inside: usize,
    /// Rays with an edge point.
    pub rays: usize,
}

/// Coverage `(p − b)·d / |d|²` of one pixel (0 for a foreign colour), as in
/// [`soft_centroid`].
#[inline(always)]
fn coverage(p: [f32; 3], bg: [f32; 3], dir: [f32; 3], inv_d2: f32, foreign2: f32) -> f32 {
    let q = [p[0] - bg[0], p[1] - bg[1], p[2] - bg[2]];
    let dot = q[0] * dir[0] + q[1] * dir[1] + q[2] * dir[2];
    let qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
    // Both sides computed, then selected: no branch, so a loop over pixels
    // (`row_moments`) runs lanes side by side.
    let c = (dot * inv_d2).clamp(0.0, 1.0);
    if qq - dot * dot * inv_d2 > foreign2 {
        0.0
    } else {
        c
    }
}

/// The principal second moments `(λ₁, λ₂)`, `λ₁ ≥ λ₂`, px², of the coverage (as for
/// [`soft_centroid`], along `s0.bg → s0.bg + s0.dir`, foreign colours and negative
/// coverage left out) over the pixels within `win` of `(cu, cv)`, about the coverage's
/// own centroid, and the number of pixels covered at least half (the area inside the
/// edge's middle, px², which a glow's faint halo does not enlarge). `None` without
/// a pixel covered half.
///
/// A disc blurred by any isotropic point spread gets the spread's variance added to both
/// moments; cutting part of it away by a straight edge (a boom, a motor, the image
/// border) lowers the moment across the cut more than the one along it, so `λ₁ − λ₂`
/// measures what is missing whatever the blur (see `DetectorConfig::max_spread`).
pub(crate) fn coverage_moments(
    src: &Src<'_>,
    s0: &Soft,
    (cu, cv): (f64, f64),
    win: f64,
) -> Option<(f64, f64, f64)> {
    let d2 = s0.dir.iter().map(|&d| d * d).sum::<f32>();
    if d2 <= 1.0 {
        return None;
    }
    let foreign = FOREIGN_REL * f64::from(d2).sqrt() + FOREIGN_ABS_DN;
    let (inv_d2, foreign2) = (1.0 / d2, (foreign * foreign) as f32);
    let (mut sw, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut half = 0u32;
    for y in src.disc_rows(cv, win) {
        let Some((xa, xb)) = src.disc_span(cu, cv, win, y) else {
            continue;
        };
        let i = y * src.width;
        let x0 = (xa as f64 - cu) as f32;
        let row = if src.yuyv {
            row_moments::<2>(
                &src.data[2 * (i + xa)..2 * (i + xb + 1)],
                s0,
                inv_d2,
                foreign2,
                x0,
            )
        } else {
            row_moments::<3>(
                &src.data[3 * (i + xa)..3 * (i + xb + 1)],
                s0,
                inv_d2,
                foreign2,
                x0,
            )
        };
        let dy = y as f64 - cv;
        half += row.half;
        sw += row.w;
        sx += row.wx;
        sy += row.w * dy;
        sxx += row.wxx;
        syy += row.w * dy * dy;
        sxy += row.wx * dy;
    }
    if sw <= 0.0 || half == 0 {
        return None;
    }
    let (mx, my) = (sx / sw, sy / sw);
    let (a, b, c) = (sxx / sw - mx * mx, syy / sw - my * my, sxy / sw - mx * my);
    let mid = 0.5 * (a + b);
    let root = (0.25 * (a - b) * (a - b) + c * c).sqrt();
    Some((mid + root, mid - root, f64::from(half)))
}

/// Lanes of [`row_moments`]: its sums are kept per lane, so the processor runs that many
/// pixels side by side.
const MOMENT_LANES: usize = 8;

/// One row's sums for [`coverage_moments`]: `Σ w`, `Σ w·dx`, `Σ w·dx²` and the pixels
/// covered at least half.
struct RowMoments {
    w: f64,
    wx: f64,
    wxx: f64,
    half: u32,
}

/// [`RowMoments`] of the pixels `bytes` (YUYV, `BPP` 2: colour `[Y, 0, 0]`; RGB, `BPP`
/// 3), the first at offset `x0` from the centre: the coverage of [`coverage`], summed in
/// `f32` per lane ([`MOMENT_LANES`]; a row holds a few dozen terms of O(1..100), far
/// below `f32`'s rounding at the spread test's scale), the lanes added in `f64`. The last
/// chunk is padded with the background colour, whose coverage is exactly 0.
#[inline(always)]
fn row_moments<const BPP: usize>(
    bytes: &[u8],
    s0: &Soft,
    inv_d2: f32,
    foreign2: f32,
    x0: f32,
) -> RowMoments {
    let (bg, dir) = (s0.bg, s0.dir);
    let (mut aw, mut awx, mut awxx) = (
        [0.0f32; MOMENT_LANES],
        [0.0f32; MOMENT_LANES],
        [0.0f32; MOMENT_LANES],
    );
    let mut ah = [0u32; MOMENT_LANES];
    let mut dx0 = x0;
    for chunk in bytes.chunks(BPP * MOMENT_LANES) {
        let mut p = [bg; MOMENT_LANES];
        for (pl, px) in p.iter_mut().zip(chunk.chunks_exact(BPP)) {
            *pl = if BPP == 2 {
                [f32::from(px[0]), 0.0, 0.0]
            } else {
                [f32::from(px[0]), f32::from(px[1]), f32::from(px[2])]
            };
        }
        for (l, &pl) in p.iter().enumerate() {
            let w = coverage(pl, bg, dir, inv_d2, foreign2);
            let dx = dx0 + l as f32;
            aw[l] += w;
            awx[l] += w * dx;
            awxx[l] += w * dx * dx;
            ah[l] += u32::from(w >= 0.5);
        }
        dx0 += MOMENT_LANES as f32;
    }
    let sum = |a: [f32; MOMENT_LANES]| a.iter().map(|&v| f64::from(v)).sum::<f64>();
    RowMoments {
        w: sum(aw),
        wx: sum(awx),
        wxx: sum(awxx),
        half: ah.iter().sum(),
    }
}

/// `√(x² + y²)` without `hypot`'s overflow care (small pixel offsets only).
#[inline(always)]
fn dist(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// The coverage axis of [`coverage`].
#[derive(Debug, Clone, Copy)]
struct CovParams {
    bg: [f32; 3],
    dir: [f32; 3],
    inv_d2: f32,
    foreign2: f32,
}

/// Bilinear sampling of pixel coverages over a patch of the image, each pixel's
/// coverage computed on first use (NaN in `patch`: not yet), or for YUYV looked up by
/// its luma.
struct Sampler<'p, 's> {
    patch: &'p mut [f32],
    /// YUYV: the coverage of each luma value (a YUYV colour is `[Y, 0, 0]`), by the same
    /// expression; `patch` is then unused.
    luma_cov: Option<[f32; 256]>,
    src: &'p Src<'s>,
    cp: CovParams,
    /// Where the patch lies in the image, and its size.
    x0: usize,
    y0: usize,
    pw: usize,
    ph: usize,
    /// `pw − 1` and `ph − 1`, the largest patch offsets a sample may have.
    fx_max: f64,
    fy_max: f64,
}

impl Sampler<'_, '_> {
    /// Coverage of patch cell `j`, image pixel `i` (`y · width + x`); `YUYV`: from
    /// `luma_cov`.
    #[inline(always)]
    fn cell<const YUYV: bool>(&mut self, j: usize, i: usize) -> f32 {
        if YUYV && let Some(lut) = &self.luma_cov {
            return lut[self.src.data[2 * i] as usize];
        }
        let c = self.patch[j];
        if !c.is_nan() {
            return c;
        }
        let cp = &self.cp;
        let c = coverage(self.src.colour_at(i), cp.bg, cp.dir, cp.inv_d2, cp.foreign2);
        self.patch[j] = c;
        c
    }

    /// Bilinear coverage at image point `(x, y)`, `None` outside the patch (`YUYV` as
    /// for [`Sampler::cell`]).
    #[inline(always)]
    fn at<const YUYV: bool>(&mut self, x: f64, y: f64) -> Option<f32> {
        let (fx, fy) = (x - self.x0 as f64, y - self.y0 as f64);
        if fx < 0.0 || fy < 0.0 || fx > self.fx_max || fy > self.fy_max {
            return None;
        }
        let (pw, width) = (self.pw, self.src.width);
        // 0 ≤ fx, fy < 2¹⁵ (the image size): the u32 truncation is the usize one.
        let (ix, iy) = (
            (fx as u32 as usize).min(pw - 2),
            (fy as u32 as usize).min(self.ph - 2),
        );
        let (ax, ay) = ((fx - ix as f64) as f32, (fy - iy as f64) as f32);
        let j = iy * pw + ix;
        let i = (self.y0 + iy) * width + self.x0 + ix;
        let (c00, c10, c01, c11) = (
            self.cell::<YUYV>(j, i),
            self.cell::<YUYV>(j + 1, i + 1),
            self.cell::<YUYV>(j + pw, i + width),
            self.cell::<YUYV>(j + pw + 1, i + width + 1),
        );
        let top = c00 + ax * (c10 - c00);
        let bot = c01 + ax * (c11 - c01);
        Some(top + ay * (bot - top))
    }
}

/// The limb points of [`limb_fit`]: along each ray from `c` in direction `dirs`, the
/// coverage is marched outwards from `t0` in ½-px steps to its ½ crossing (interpolated
/// between the samples around it; `t0` itself when the first sample is below ½), while
/// `t < t_max`. Rays that leave the patch give no point. `YUYV` tells which of the
/// sampler's coverage sources to use.
#[inline(always)]
fn limb_points<'d, const YUYV: bool>(
    sampler: &mut Sampler<'_, '_>,
    c: (f64, f64),
    dirs: impl Iterator<Item = &'d (f64, f64)>,
    (t0, t_max): (f64, f64),
    pts: &mut Vec<(f64, f64)>,
) {
    let mut at = |x: f64, y: f64| sampler.at::<YUYV>(x, y);
    for &(dx, dy) in dirs {
        let mut t = t0;
        let Some(mut prev) = at(c.0 + t * dx, c.1 + t * dy) else {
            continue;
        };
        let mut edge = None;
        if prev < 0.5 {
            edge = Some(t0);
        }
        while edge.is_none() && t < t_max {
            let tn = t + LIMB_STEP_PX;
            let Some(cov) = at(c.0 + tn * dx, c.1 + tn * dy) else {
                break;
            };
            if cov < 0.5 {
                edge =
                    Some(t + LIMB_STEP_PX * ((prev - 0.5) / (prev - cov)).clamp(0.0, 1.0) as f64);
            }
            prev = cov;
            t = tn;
        }
        if let Some(rho) = edge {
            pts.push((c.0 + rho * dx, c.1 + rho * dy));
        }
    }
}

/// Inlier bands of the successive limb fits, px.
const LIMB_BANDS_PX: [f64; 3] = [1.0, 0.6, 0.4];

/// Fewest limb rays (blobs with 2π r < 24); must divide [`LIMB_RAYS_MAX`].
const LIMB_RAYS_MIN: usize = 16;
/// Largest number of limb rays: 32 edge points with σ ≈ 0.1 px give the centre to
/// ≈ 0.1·√(2/32) ≈ 0.025 px, below the figure to reach.
const LIMB_RAYS_MAX: usize = 32;
/// March step along a limb ray, px; the crossing is interpolated linearly between the
/// two samples around it (the bilinear coverage is nearly linear over ½ px of a ray).
const LIMB_STEP_PX: f64 = 0.5;
/// How far inside the soft-area radius the limb rays start, px: an occluder that hides
/// part of the limb comes in from outside the disc, so it crosses the last 1 px of
/// every ray it hides (a boom into the ball's centre, a motor over its top).
const LIMB_START_IN_PX: f64 = 1.0;
/// Floor of the inside/outside cut of the limb fit, px: edge points of a whole disc
/// scatter by σ ≈ 0.05–0.1 px (noise over a ≈ 100 DN/px coverage ramp) plus the
/// pixel-grid ripple of a box-filtered edge (≲ 0.1 px); 0.3 px is ≥ 3σ of both.
const LIMB_CUT_MIN_PX: f64 = 0.3;

/// Edge-based check of a round blob's limb. Along `2π r` rays from the soft centre
/// `s0` the coverage (bilinear over a patch of pixel coverages, foreign colours 0) is
/// marched outwards from `max(r/2, r − LIMB_START_IN_PX)` in ½-px steps to its ½ crossing, the disc's outline. A
/// circle is fitted to these points (Kåsa's algebraic fit) three times, each on the
/// points within [`LIMB_BANDS_PX`] of the last circle; a ray ending more than
/// `max(3σ, LIMB_CUT_MIN_PX)` inside the final circle (σ = 1.4826 × the median of the
/// residuals outside it, which no occluder can produce) is hidden. An occluder
/// only removes coverage, so its rays end *inside* the circle: `inside` counts them.
/// Rays that leave the image are not used. `None` when fewer than 8 rays remain.
pub(crate) fn limb_fit(src: &Src<'_>, s0: &Soft, s: &mut SoftScratch) -> Option<LimbFit> {
    limb_rays(src, s0, s)?;
    let n = s.pts.len();
    if n < 8 {
        return None;
    }
    fit_limb_points(s0, s, n)
}

/// The limb points of [`limb_fit`] in `s.pts` (replacing what it held): the rays'
/// ½-coverage crossings from the soft centre `s0`, out to `s0.radius + 2.5` px. `None`
/// (`s.pts` left as it was) when the patch or the colour axis is too small.
fn limb_rays(src: &Src<'_>, s0: &Soft, s: &mut SoftScratch) -> Option<()> {
    let r0 = s0.radius;
    let half = fceil(r0 + 3.5) as isize;
    let (cx, cy) = (ffloor(s0.u) as isize, ffloor(s0.v) as isize);
    let x0 = (cx - half).max(0) as usize;
    let y0 = (cy - half).max(0) as usize;
    let x1 = ((cx + half + 1) as usize).min(src.width - 1);
    let y1 = ((cy + half + 1) as usize).min(src.height - 1);
    if x1 <= x0 + 2 || y1 <= y0 + 2 {
        return None;
    }
    let (pw, ph) = (x1 - x0 + 1, y1 - y0 + 1);
    let d2 = s0.dir.iter().map(|d| d * d).sum::<f32>();
    if d2 <= 1.0 {
        return None;
    }
    let foreign = FOREIGN_REL as f32 * d2.sqrt() + FOREIGN_ABS_DN as f32;
    let (inv_d2, foreign2) = (1.0 / d2, foreign * foreign);
    // Coverage of the patch's pixels, computed on first use (NaN: not yet): the rays
    // touch only a band around the limb.
    let cp = CovParams {
        bg: s0.bg,
        dir: s0.dir,
        inv_d2,
        foreign2,
    };
    s.patch.clear();
    let luma_cov = if src.yuyv {
        Some(std::array::from_fn(|v| {
            coverage([v as f32, 0.0, 0.0], cp.bg, cp.dir, cp.inv_d2, cp.foreign2)
        }))
    } else {
        s.patch.resize(pw * ph, f32::NAN);
        None
    };
    let mut sampler = Sampler {
        patch: &mut s.patch,
        luma_cov,
        src,
        cp,
        x0,
        y0,
        pw,
        ph,
        fx_max: (pw - 1) as f64,
        fy_max: (ph - 1) as f64,
    };
    // 2π r rays, rounded to 16 or 32 (directions from a table).
    let n_rays = if std::f64::consts::TAU * r0 < 24.0 {
        LIMB_RAYS_MIN
    } else {
        LIMB_RAYS_MAX
    };
    s.pts.clear();
    let (t0, t_max) = ((0.5 * r0).max(r0 - LIMB_START_IN_PX), r0 + 2.5);
    let dirs = s.dirs.iter().step_by(LIMB_RAYS_MAX / n_rays);
    if src.yuyv {
        limb_points::<true>(&mut sampler, (s0.u, s0.v), dirs, (t0, t_max), &mut s.pts);
    } else {
        limb_points::<false>(&mut sampler, (s0.u, s0.v), dirs, (t0, t_max), &mut s.pts);
    }
    Some(())
}

/// [`limb_fit`]'s three circle fits and hidden-ray count on its `n ≥ 8` points `s.pts`.
fn fit_limb_points(s0: &Soft, s: &mut SoftScratch, n: usize) -> Option<LimbFit> {
    // The fits' per-point terms, in coordinates centred on the soft centre (the same
    // for every fit).
    s.kasa.clear();
    s.kasa.extend(
        s.pts
            .iter()
            .map(|&(x, y)| KasaTerms::new(x - s0.u, y - s0.v)),
    );
    // Start from the soft centre and the median edge radius (robust to a hidden arc),
    // then two fits, each on the points within the cut of the previous circle.
    s.res.clear();
    s.res.extend(s.kasa.iter().map(|k| k.z.sqrt()));
    let mut c = (s0.u, s0.v, median(&mut s.res)?);
    // Refit on the points within a shrinking band of the last circle: the start is
    // biased towards the visible side (the soft centre), so a tight band at once could
    // keep a shallow cut; 1 px, then 0.6, then 0.4 px (≥ 3σ of whole-limb edge points).
    for band in LIMB_BANDS_PX {
        c = circle_kasa(&s.pts, &s.kasa, c, band, (s0.u, s0.v))?;
    }
    // Noise scale from the residuals outside the circle only: an occluder pulls edges
    // inwards, never outwards, so those are free of it (the median of |e| for a
    // half-normal is 0.6745 σ, as for the MAD).
    s.res.clear();
    s.res
        .extend(s.pts.iter().map(|&(x, y)| dist(x - c.0, y - c.1) - c.2));
    // The positive residuals first (their order does not change their median).
    let mut k = 0;
    for i in 0..s.res.len() {
        if s.res[i] > 0.0 {
            s.res.swap(k, i);
            k += 1;
        }
    }
    let (outside, rest) = s.res.split_at_mut(k);
    let sigma = if outside.len() >= 4 {
        1.4826 * median(outside)?
    } else {
        0.0
    };
    let cut = (3.0 * sigma).max(LIMB_CUT_MIN_PX);
    // −cut < 0: the rays ending inside the circle are among the rest.
    let inside = rest.iter().filter(|&&e| e < -cut).count();
    Some(LimbFit {
        cu: c.0,
        cv: c.1,
        r: c.2,
        inside,
        rays: n,
    })
}

/// The terms one point adds to the sums of [`circle_kasa`]: `u`, `v` (the point
/// relative to the fit's origin), `z = u² + v²` and the products of the normal
/// equations.
#[derive(Debug, Clone, Copy)]
struct KasaTerms {
    u: f64,
    v: f64,
    z: f64,
    uu: f64,
    uv: f64,
    vv: f64,
    uz: f64,
    vz: f64,
}

impl KasaTerms {
    #[inline(always)]
    fn new(u: f64, v: f64) -> Self {
        let z = u * u + v * v;
        KasaTerms {
            u,
            v,
            z,
            uu: u * u,
            uv: u * v,
            vv: v * v,
            uz: u * z,
            vz: v * z,
        }
    }
}

/// Kåsa's algebraic circle fit to the points of `pts` within `band` of the circle `c`
/// (`|dist − r| ≤ band`): least squares on `x² + y² + D x + E y + F = 0`, in
/// coordinates centred on `origin` (`terms[i]`: point `i`'s [`KasaTerms`] there). With
/// the edge points spread over most of the circle (a whole or nearly whole limb) its
/// bias is far below the points' scatter, and it needs no iteration. `None` with fewer
/// than 8 such points.
fn circle_kasa(
    pts: &[(f64, f64)],
    terms: &[KasaTerms],
    c: (f64, f64, f64),
    band: f64,
    origin: (f64, f64),
) -> Option<(f64, f64, f64)> {
    let (mut sxx, mut sxy, mut syy, mut sx, mut sy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut sxz, mut syz, mut sz) = (0.0, 0.0, 0.0);
    let mut count = 0usize;
    for (&(x, y), k) in pts.iter().zip(terms) {
        if (dist(x - c.0, y - c.1) - c.2).abs() > band {
            continue;
        }
        count += 1;
        sxx += k.uu;
        sxy += k.uv;
        syy += k.vv;
        sx += k.u;
        sy += k.v;
        n += 1.0;
        sxz += k.uz;
        syz += k.vz;
        sz += k.z;
    }
    if count < 8 {
        return None;
    }
    let m = nalgebra::Matrix3::new(sxx, sxy, sx, sxy, syy, sy, sx, sy, n);
    let sol = m.lu().solve(&nalgebra::Vector3::new(-sxz, -syz, -sz))?;
    let (d, e, f) = (sol[0], sol[1], sol[2]);
    let r2 = 0.25 * (d * d + e * e) - f;
    if !(r2.is_finite() && r2 > 0.0) {
        return None;
    }
    Some((origin.0 - 0.5 * d, origin.1 - 0.5 * e, r2.sqrt()))
}

/// Upper median (the ⌊n/2⌋-th smallest value) of `v`, reordering it in place; `None` when
/// it is empty. The one median of the crate (the circle fit uses it too).
pub(crate) fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Some(*m)
}

/// A circle of *known* radius through a partly hidden limb.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KnownFit {
    pub cu: f64,
    pub cv: f64,
}

/// Band of a limb point on the known circle, px: the ½-coverage edge points of a whole
/// limb scatter by σ ≲ 0.15 px (see [`LIMB_CUT_MIN_PX`]) and the predicted radius is
/// good to ≈ 3 % (≈ 0.15 px at r = 5); 0.5 px is ≈ 3σ of both together.
const KNOWN_BAND_PX: f64 = 0.5;

/// Most points whose every pair `known_radius_fit` tries as a candidate centre: 16
/// points spread over a visible arc of at least half the circle give pairs from a few
/// degrees to ≈ 180° apart, so a circle through two inliers well apart is among the
/// candidates (and refined on all the points afterwards).
const KNOWN_PAIR_POINTS: usize = 16;

/// Points per chunk of `known_radius_fit`'s candidate test (between its give-up checks).
const KNOWN_CHUNK: usize = 8;

/// Limits of `known_radius_fit`'s point classes on squared distances to a candidate
/// centre, for a radius `r` with `2·KNOWN_BAND_PX < r < 10⁶`: with `e = |p − c| − r` as
/// `dist` computes it, a point is *on* the circle when `|e| ≤ KNOWN_BAND_PX` and *well
/// outside* when `e > 2·KNOWN_BAND_PX`. Each limit `(r + t)²` is widened by a relative
/// [`KNOWN_MARGIN`] on both sides: a squared distance beyond it is on its side of the
/// limit for `e` too (the square root and the subtraction are correctly rounded and
/// monotonic, and rounding moves `e` by ≲ 10⁻¹⁶ · r, far less than the margin's
/// ≈ 5·10⁻¹⁰ · r), so a point so classified gets the same class as by `e`; a point
/// within a margin is left to the exact test.
#[derive(Debug, Clone, Copy)]
struct KnownBands {
    /// `(r − band)²` widened down and up.
    on_lo: (f64, f64),
    /// `(r + band)²` widened.
    on_hi: (f64, f64),
    /// `(r + 2·band)²` widened.
    out: (f64, f64),
}

/// Relative widening of [`KnownBands`]' limits.
const KNOWN_MARGIN: f64 = 1e-9;

impl KnownBands {
    fn new(r: f64) -> Option<Self> {
        if !(r > 2.0 * KNOWN_BAND_PX && r < 1e6) {
            return None;
        }
        let widen = |t: f64| {
            let t2 = t * t;
            (t2 * (1.0 - KNOWN_MARGIN), t2 * (1.0 + KNOWN_MARGIN))
        };
        Some(KnownBands {
            on_lo: widen(r - KNOWN_BAND_PX),
            on_hi: widen(r + KNOWN_BAND_PX),
            out: widen(r + 2.0 * KNOWN_BAND_PX),
        })
    }

    /// Points of `(xs, ys)` on the circle about `(cu, cv)` and well outside it, or
    /// `None` when one lies within a margin of a limit.
    #[inline(always)]
    fn count(&self, xs: &[f64], ys: &[f64], cu: f64, cv: f64) -> Option<(usize, usize)> {
        let (mut on, mut out, mut unsure) = (0usize, 0usize, false);
        for (&x, &y) in xs.iter().zip(ys) {
            // As `dist` squares (the same operations in the same order).
            let (dx, dy) = (x - cu, y - cv);
            let d2 = dx * dx + dy * dy;
            let is_on = (d2 > self.on_lo.1) & (d2 < self.on_hi.0);
            let is_out = d2 > self.out.1;
            let is_neither = (d2 < self.on_lo.0) | ((d2 > self.on_hi.1) & (d2 < self.out.0));
            on += usize::from(is_on);
            out += usize::from(is_out);
            unsure |= !(is_on | is_out | is_neither);
        }
        (!unsure).then_some((on, out))
    }
}

/// The centre of a ball of known image radius `r` (from a pose: `f·R/depth`) whose limb
/// is partly hidden. Limb points come from [`limb_fit`]'s rays, cast from the soft centre
/// out to `r + 2.5` px; an occluder ends its rays *inside* the true circle, never
/// outside, so of the centres through each pair of points (two per pair) the one with
/// the most points on the circle and at most a tenth well outside it (noise, glow) wins, and is refined by
/// Gauss–Newton on the points within [`KNOWN_BAND_PX`]. With the radius known, two
/// parameters rest on the visible arc, far better conditioned than a free circle on a
/// short arc. `None` with fewer than 6 points on the circle.
pub(crate) fn known_radius_fit(
    src: &Src<'_>,
    s0: &Soft,
    r: f64,
    s: &mut SoftScratch,
) -> Option<KnownFit> {
    if !(r.is_finite() && r > 0.5) {
        return None;
    }
    let probe = Soft { radius: r, ..*s0 };
    // Only the limb points: limb_fit's own circle fits would be thrown away.
    s.pts.clear();
    let _ = limb_rays(src, &probe, s);
    let pts = &s.pts;
    let n = pts.len();
    if n < 6 {
        return None;
    }
    // Whether the point `(x, y)` lies on the circle about `(cu, cv)`, and whether well
    // outside it (exclusive: on means within the band, outside beyond twice it).
    let class = |x: f64, y: f64, cu: f64, cv: f64| -> (bool, bool) {
        let d = dist(x - cu, y - cv) - r;
        (d.abs() <= KNOWN_BAND_PX, d > 2.0 * KNOWN_BAND_PX)
    };
    // The points of `pts` on the circle about `(cu, cv)` and well outside it.
    let count = |pts: &[(f64, f64)], cu: f64, cv: f64| -> (usize, usize) {
        pts.iter().fold((0, 0), |(on, out), &(x, y)| {
            let (is_on, is_out) = class(x, y, cu, cv);
            (on + usize::from(is_on), out + usize::from(is_out))
        })
    };
    let score = |cu: f64, cv: f64| -> (usize, usize) { count(pts, cu, cv) };
    // Whether the circle at (cu, cv) has at least `need` points on it and at most a
    // tenth well outside (its count on it if so), as `score` would say, but given up as
    // soon as the rest of the points cannot change the answer.
    let max_out = n / 10;
    // The answer depends only on the final counts of points on the circle and well
    // outside it (`score`'s), so the points are taken in chunks, each classified by its
    // squared distance against the band limits squared (no square root; see
    // `KnownBands`), and the same two give-ups are checked between chunks.
    let bands = KnownBands::new(r).filter(|_| n <= LIMB_RAYS_MAX);
    let (mut xs, mut ys) = ([0.0; LIMB_RAYS_MAX], [0.0; LIMB_RAYS_MAX]);
    if bands.is_some() {
        for (k, &(x, y)) in pts.iter().enumerate() {
            xs[k] = x;
            ys[k] = y;
        }
    }
    let beats = |cu: f64, cv: f64, need: usize| -> Option<usize> {
        let (mut on, mut out) = (0, 0);
        if let Some(b) = &bands {
            let mut k = 0;
            while k < n {
                if on + (n - k) < need {
                    return None;
                }
                let end = (k + KNOWN_CHUNK).min(n);
                match b.count(&xs[k..end], &ys[k..end], cu, cv) {
                    Some((c_on, c_out)) => {
                        on += c_on;
                        out += c_out;
                    }
                    // A point too close to a band limit to tell by its square: exactly.
                    None => {
                        let (c_on, c_out) = count(&pts[k..end], cu, cv);
                        on += c_on;
                        out += c_out;
                    }
                }
                if out > max_out {
                    return None;
                }
                k = end;
            }
            return (on >= need).then_some(on);
        }
        for (k, &(x, y)) in pts.iter().enumerate() {
            if on + (n - k) < need {
                return None;
            }
            let (is_on, is_out) = class(x, y, cu, cv);
            if is_on {
                on += 1;
            } else if is_out {
                out += 1;
                if out > max_out {
                    return None;
                }
            }
        }
        (on >= need).then_some(on)
    };
    let mut best: Option<(f64, f64, usize)> = None;
    // Candidate centres from the pairs of every other point when there are more than
    // `KNOWN_PAIR_POINTS`: a quarter of the pairs. Each candidate is still scored on
    // every point, and the Gauss–Newton step below refines the winner on all the
    // points of its band, so the candidates only have to find the inlier set.
    let step = if n > KNOWN_PAIR_POINTS { 2 } else { 1 };
    'pairs: for i in (0..n).step_by(step) {
        for j in (i + step..n).step_by(step) {
            // With all `n` points on the best circle no candidate can beat it (`beats`
            // would refuse each at once): the rest of the pairs are not looked at.
            if best.is_some_and(|(_, _, on)| on >= n) {
                break 'pairs;
            }
            let (a, b) = (pts[i], pts[j]);
            let (mx, my) = (0.5 * (a.0 + b.0), 0.5 * (a.1 + b.1));
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let chord = dist(dx, dy);
            if chord < 0.5 || chord > 2.0 * r {
                continue;
            }
            let h = (r * r - 0.25 * chord * chord).max(0.0).sqrt();
            let (nx, ny) = (-dy / chord, dx / chord);
            for sign in [1.0, -1.0] {
                let (cu, cv) = (mx + sign * h * nx, my + sign * h * ny);
                // A candidate replaces the best only with strictly more points on it.
                let need = best.map_or(0, |(_, _, b)| b + 1);
                if let Some(on) = beats(cu, cv, need) {
                    best = Some((cu, cv, on));
                }
            }
        }
    }
    let (mut cu, mut cv, _) = best?;
    // Gauss–Newton on the centre: minimise Σ (|p − c| − r)² over the points on the circle.
    for _ in 0..5 {
        let (mut jtj, mut jtr) = (nalgebra::Matrix2::zeros(), nalgebra::Vector2::zeros());
        for &(x, y) in pts {
            let d = dist(x - cu, y - cv);
            let e = d - r;
            if e.abs() > KNOWN_BAND_PX || d < 1e-9 {
                continue;
            }
            let j = nalgebra::Vector2::new(-(x - cu) / d, -(y - cv) / d);
            jtj += j * j.transpose();
            jtr += j * e;
        }
        let step = jtj.lu().solve(&(-jtr))?;
        cu += step[0];
        cv += step[1];
        if step.norm() < 1e-6 {
            break;
        }
    }
    let (inliers, out) = score(cu, cv);
    if inliers < 6 || out > n / 10 {
        return None;
    }
    // The visible limb must span more than a half circle: a circle of radius r through
    // an arc of more than 180° is unique, through a shorter one it can slide along the
    // cut (the centre is then not determined, and the ball is more than half hidden).
    s.res.clear();
    s.res.extend(
        pts.iter()
            .filter(|&&(x, y)| (dist(x - cu, y - cv) - r).abs() <= KNOWN_BAND_PX)
            .map(|&(x, y)| (y - cv).atan2(x - cu)),
    );
    s.res.sort_by(f64::total_cmp);
    let mut gap = s.res[0] + std::f64::consts::TAU - s.res[s.res.len() - 1];
    for w in s.res.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    // One ray spacing of slack: the arc's end points are partly cut by the occluder.
    let spacing = std::f64::consts::TAU / n.max(LIMB_RAYS_MIN) as f64;
    (gap < std::f64::consts::PI + spacing).then_some(KnownFit { cu, cv })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use kestrel_types::rng::Rng;

    /// The classes of `known_radius_fit` by the distance itself, as it had them.
    fn known_classes_exact(xs: &[f64], ys: &[f64], cu: f64, cv: f64, r: f64) -> (usize, usize) {
        let (mut on, mut out) = (0, 0);
        for (&x, &y) in xs.iter().zip(ys) {
            let d = dist(x - cu, y - cv) - r;
            if d.abs() <= KNOWN_BAND_PX {
                on += 1;
            } else if d > 2.0 * KNOWN_BAND_PX {
                out += 1;
            }
        }
        (on, out)
    }

    /// Given points at random distances and points placed on the band limits (to the
    /// last bits, where the squared test cannot tell), when `KnownBands::count` answers,
    /// then its counts are those of the distances themselves; it leaves the points on a
    /// limit to the exact test.
    #[test]
    fn known_bands_count_as_the_distances_do() {
        let mut rng = Rng::new(0x6b6e);
        let mut unsure = 0;
        for case in 0..20_000 {
            let r = 1.01 + 30.0 * rng.uniform();
            let (cu, cv) = (640.0 * rng.uniform(), 480.0 * rng.uniform());
            let bands = KnownBands::new(r).unwrap();
            let (mut xs, mut ys) = ([0.0; KNOWN_CHUNK], [0.0; KNOWN_CHUNK]);
            for k in 0..KNOWN_CHUNK {
                let a = std::f64::consts::TAU * rng.uniform();
                // Some cases put points on a limit, nudged by a few ulps (unsure) or by
                // 2–3 margins (sure, and right).
                let limit = [
                    r - KNOWN_BAND_PX,
                    r + KNOWN_BAND_PX,
                    r + 2.0 * KNOWN_BAND_PX,
                ][k % 9 / 3];
                let rho = if case % 3 == 0 && k % 3 == 0 {
                    let ulps = (rng.uniform() * 8.0) as i64 - 4;
                    f64::from_bits((limit.to_bits() as i64 + ulps) as u64)
                } else if case % 3 == 1 && k % 3 == 0 {
                    let side = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                    limit * (1.0 + side * (1.0 + 0.5 * rng.uniform()) * KNOWN_MARGIN)
                } else {
                    (r + 3.0 * (rng.uniform() - 0.5)).max(0.0)
                };
                xs[k] = cu + rho * a.cos();
                ys[k] = cv + rho * a.sin();
            }
            match bands.count(&xs, &ys, cu, cv) {
                Some(c) => assert_eq!(c, known_classes_exact(&xs, &ys, cu, cv, r), "case {case}"),
                None => unsure += 1,
            }
        }
        // The nudged points land within the margin: the exact path is exercised.
        assert!(unsure > 1000, "{unsure}");
    }

    /// Lower median by sorting: the ⌊n/2⌋-th smallest value.
    fn sorted_median(v: &mut [u8]) -> f64 {
        v.sort_unstable();
        v[v.len() / 2] as f64
    }

    /// The range-tracking, two-copy histogram gives the medians a sort gives, for RGB
    /// (three channels) and YUYV (luma only, the others 0), over many uses of one
    /// histogram (each use must leave it clear for the next).
    #[test]
    fn hist3_medians_equal_sorted_medians() {
        let mut rng = Rng::new(31);
        let mut h = Hist3::new();
        for trial in 0..2000 {
            let n = 1 + (rng.uniform() * 300.0) as usize;
            // Clustered (a flat background) or spread values.
            let (centre, spread) = (rng.uniform() * 255.0, [2.0, 20.0, 255.0][trial % 3]);
            let yuyv = trial % 2 == 1;
            let bpp = if yuyv { 2 } else { 3 };
            let bytes: Vec<u8> = (0..n * bpp)
                .map(|_| (centre + spread * (rng.uniform() - 0.5)).clamp(0.0, 255.0) as u8)
                .collect();
            // Counted in random pieces, as the ring's row segments are.
            let mut i = 0;
            while i < n {
                let len = (1 + (rng.uniform() * 9.0) as usize).min(n - i);
                let piece = &bytes[bpp * i..bpp * (i + len)];
                if yuyv {
                    h.push_bytes::<1, 2>(piece);
                } else {
                    h.push_bytes::<3, 3>(piece);
                }
                i += len;
            }
            let got = if yuyv {
                h.take_medians::<1>()
            } else {
                h.take_medians::<3>()
            }
            .unwrap();
            for (k, &got_k) in got.iter().enumerate() {
                let want = if yuyv && k > 0 {
                    0.0
                } else {
                    let mut ch: Vec<u8> = bytes.iter().skip(k).step_by(bpp).copied().collect();
                    sorted_median(&mut ch)
                };
                assert_eq!(got_k, want, "trial {trial}, channel {k}, n {n}");
            }
            assert!(
                h.is_clear() && h.bins.iter().all(|&b| b == 0),
                "trial {trial}"
            );
        }
        assert_eq!(h.take_medians::<3>(), None);
    }

    /// The soft centroid's sums, pixel after pixel in row order as the weights were
    /// always summed: the reference for [`weigh_rows`].
    fn weigh_rows_one_by_one(
        src: &Src<'_>,
        rows: &[(usize, usize, usize)],
        cp: &CovParams,
    ) -> (f64, f64, f64) {
        let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        for &(y, xa, xb) in rows {
            let (mut rw, mut rx) = (0.0f32, 0.0f32);
            for x in xa..=xb {
                let w = soft_weight(src.colour_at(y * src.width + x), cp);
                rw += w;
                rx += w * (x - xa) as f32;
            }
            sw += rw as f64;
            sx += rx as f64 + rw as f64 * xa as f64;
            sy += rw as f64 * y as f64;
        }
        (sw, sx, sy)
    }

    /// [`weigh_rows`] (rows side by side, YUYV by a luma table) is bit-identical to
    /// summing one pixel after the other, on random images, discs and colour axes.
    #[test]
    fn weigh_rows_is_bit_identical_to_pixel_by_pixel_sums() {
        let mut rng = Rng::new(32);
        let (w, h) = (48usize, 40usize);
        let mut weights = Vec::new();
        for trial in 0..400 {
            let yuyv = trial % 2 == 1;
            let bpp = if yuyv { 2 } else { 3 };
            let data: Vec<u8> = (0..w * h * bpp)
                .map(|_| (rng.uniform() * 256.0) as u8)
                .collect();
            let src = Src {
                data: &data,
                width: w,
                height: h,
                yuyv,
            };
            let int = |rng: &mut Rng, lo: f64, hi: f64| rng.range(lo, hi).round() as f32;
            let bg = [0, 1, 2].map(|k| {
                if yuyv && k > 0 {
                    0.0
                } else {
                    int(&mut rng, 0.0, 255.0)
                }
            });
            let dir = [0, 1, 2].map(|k| {
                if yuyv && k > 0 {
                    0.0
                } else {
                    int(&mut rng, -255.0, 255.0)
                }
            });
            let d2 = dir
                .iter()
                .map(|&d| (d as f64).powi(2))
                .sum::<f64>()
                .max(2.0);
            let foreign = FOREIGN_REL * d2.sqrt() + FOREIGN_ABS_DN;
            let cp = CovParams {
                bg,
                dir,
                inv_d2: (1.0 / d2) as f32,
                foreign2: (foreign * foreign) as f32,
            };
            let (cu, cv, r) = (
                rng.range(-5.0, w as f64 + 5.0),
                rng.range(-5.0, h as f64 + 5.0),
                rng.range(0.3, 15.0),
            );
            let rows: Vec<(usize, usize, usize)> = src
                .disc_rows(cv, r)
                .filter_map(|y| src.disc_span(cu, cv, r, y).map(|(a, b)| (y, a, b)))
                .collect();
            let luma_w: Option<[f32; 256]> =
                yuyv.then(|| std::array::from_fn(|v| soft_weight([v as f32, 0.0, 0.0], &cp)));
            let got = weigh_rows(&src, &rows, &cp, luma_w.as_ref(), &mut weights);
            let want = weigh_rows_one_by_one(&src, &rows, &cp);
            assert_eq!(
                (got.0.to_bits(), got.1.to_bits(), got.2.to_bits()),
                (want.0.to_bits(), want.1.to_bits(), want.2.to_bits()),
                "trial {trial}: {got:?} vs {want:?}"
            );
        }
    }

    /// The integer ceil and floor equal the float ones cast to integers.
    #[test]
    fn integer_ceil_floor_match_std() {
        let mut rng = Rng::new(33);
        let xs: Vec<f64> = (0..10_000)
            .map(|_| rng.range(-1e6, 1e6))
            .chain([
                -2.0, -1.5, -1.0, -0.5, -0.0, 0.0, 0.5, 1.0, 3.0, 1e-300, -1e-300,
            ])
            .collect();
        for x in xs {
            assert_eq!(iceil(x), x.ceil() as i64, "{x}");
            assert_eq!(ifloor(x), x.floor() as i64, "{x}");
            assert_eq!(iceil(x) as f64, fceil(x), "{x}");
            assert_eq!(ifloor(x) as f64, ffloor(x), "{x}");
        }
    }
}
