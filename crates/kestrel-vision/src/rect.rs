//! Pixel rectangles: the regions the detector scans and the renderer redraws and blurs.

/// A rectangle of pixels `[u0, u1) × [v0, v1)` (columns `u`, rows `v`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PxRect {
    /// First column.
    pub u0: usize,
    /// First row.
    pub v0: usize,
    /// One past the last column.
    pub u1: usize,
    /// One past the last row.
    pub v1: usize,
}

impl PxRect {
    /// The whole `width × height` image.
    pub fn full(width: usize, height: usize) -> PxRect {
        PxRect {
            u0: 0,
            v0: 0,
            u1: width,
            v1: height,
        }
    }

    /// Whether pixel `(u, v)` lies inside.
    #[inline]
    pub fn contains(&self, u: usize, v: usize) -> bool {
        u >= self.u0 && u < self.u1 && v >= self.v0 && v < self.v1
    }

    /// Whether the rectangle holds no pixel.
    pub fn is_empty(&self) -> bool {
        self.u0 >= self.u1 || self.v0 >= self.v1
    }

    /// Whether the two rectangles share a pixel (for non-empty rectangles).
    #[inline]
    pub fn overlaps(&self, o: &PxRect) -> bool {
        self.u0 < o.u1 && o.u0 < self.u1 && self.v0 < o.v1 && o.v0 < self.v1
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, o: &PxRect) -> PxRect {
        PxRect {
            u0: self.u0.min(o.u0),
            v0: self.v0.min(o.v0),
            u1: self.u1.max(o.u1),
            v1: self.v1.max(o.v1),
        }
    }

    /// Grown by `m` pixels on every side, clipped to `w × h`; for YUYV (`even`) the
    /// column range is widened to whole pixel pairs (`w` even).
    pub fn grown(&self, m: usize, w: usize, h: usize, even: bool) -> PxRect {
        let mut r = PxRect {
            u0: self.u0.saturating_sub(m),
            v0: self.v0.saturating_sub(m),
            u1: (self.u1 + m).min(w),
            v1: (self.v1 + m).min(h),
        };
        if even {
            r.u0 &= !1;
            r.u1 = (r.u1 + 1).min(w) & !1;
        }
        r
    }
}

/// Drops empty rectangles and merges overlapping ones in place until none overlap, so
/// that no pixel is covered twice (few rectangles: the quadratic loop is cheaper than
/// anything clever).
pub fn merge_rects(rects: &mut Vec<PxRect>) {
    rects.retain(|r| !r.is_empty());
    let mut changed = true;
    while changed {
        changed = false;
        'outer: for i in 0..rects.len() {
            for j in (i + 1)..rects.len() {
                if rects[i].overlaps(&rects[j]) {
                    let u = rects[i].union(&rects[j]);
                    rects[i] = u;
                    rects.swap_remove(j);
                    changed = true;
                    break 'outer;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(u0: usize, v0: usize, u1: usize, v1: usize) -> PxRect {
        PxRect { u0, v0, u1, v1 }
    }

    #[test]
    fn merged_rects_do_not_overlap_and_cover_inputs() {
        let (a, b, c) = (r(0, 0, 10, 10), r(5, 5, 20, 12), r(30, 30, 31, 31));
        let mut v = vec![a, b, c, r(4, 4, 4, 9)];
        merge_rects(&mut v);
        assert_eq!(v.len(), 2);
        for (i, m) in v.iter().enumerate() {
            assert!(v[i + 1..].iter().all(|n| !m.overlaps(n)));
        }
        for x in [a, b, c] {
            assert!(
                v.iter()
                    .any(|m| m.contains(x.u0, x.v0) && m.contains(x.u1 - 1, x.v1 - 1))
            );
        }
    }

    #[test]
    fn overlap_is_sharing_a_pixel() {
        // Half-open: touching edges share no pixel.
        assert!(!r(0, 0, 5, 5).overlaps(&r(5, 0, 9, 5)));
        assert!(r(0, 0, 5, 5).overlaps(&r(4, 4, 9, 9)));
        assert_eq!(r(0, 2, 5, 5).union(&r(4, 0, 9, 3)), r(0, 0, 9, 5));
    }

    #[test]
    fn grown_clips_and_keeps_pixel_pairs_whole() {
        assert_eq!(r(3, 3, 7, 7).grown(2, 8, 8, false), r(1, 1, 8, 8));
        assert_eq!(r(3, 3, 6, 7).grown(0, 10, 8, true), r(2, 3, 6, 7));
        assert_eq!(r(3, 3, 7, 7).grown(1, 10, 8, true), r(2, 2, 8, 8));
    }
}
