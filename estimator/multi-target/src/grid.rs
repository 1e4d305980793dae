//! A uniform spatial hash grid over points: built in O(n) (one sort of cell keys), queried for
//! the points within an axis-aligned box. With cells as large as the largest query radius, a
//! query visits at most 3 x 3 cells, so finding every gated pair of a scan costs about
//! O(tracks + detections), not O(tracks x detections).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiplicative hasher for the grid's integer cell keys (the std SipHash is several times
/// slower and the keys are not attacker-chosen in a way that matters: a bad distribution only
/// slows lookups).
#[derive(Default)]
pub struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ u64::from(b)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

type CellMap = HashMap<u64, (u32, u32), BuildHasherDefault<CellHasher>>;

/// Points bucketed by cell.
pub struct Grid {
    cell_m: f64,
    /// Point indices ordered by cell.
    order: Vec<u32>,
    /// Cell key -> range in `order`.
    cells: CellMap,
}

/// The key of cell `(i, j)`.
#[inline]
fn key(i: i64, j: i64) -> u64 {
    ((i as u64) << 32) ^ (j as u64 & 0xffff_ffff)
}

impl Grid {
    /// A grid of square cells of side `cell_m` over `points` (non-finite points are left out).
    /// A non-positive or non-finite `cell_m` is replaced by 1 m.
    pub fn new(points: &[(f64, f64)], cell_m: f64) -> Self {
        let cell_m = if cell_m.is_finite() && cell_m > 0.0 {
            cell_m
        } else {
            1.0
        };
        let mut keyed: Vec<(u64, u32)> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.0.is_finite() && p.1.is_finite())
            .map(|(i, p)| {
                let (ci, cj) = Self::cell_of(cell_m, p.0, p.1);
                (key(ci, cj), i as u32)
            })
            .collect();
        keyed.sort_unstable();
        let mut cells = CellMap::with_capacity_and_hasher(keyed.len(), Default::default());
        let mut start = 0usize;
        while start < keyed.len() {
            let k = keyed[start].0;
            let mut end = start + 1;
            while end < keyed.len() && keyed[end].0 == k {
                end += 1;
            }
            cells.insert(k, (start as u32, end as u32));
            start = end;
        }
        Self {
            cell_m,
            order: keyed.into_iter().map(|(_, i)| i).collect(),
            cells,
        }
    }

    #[inline]
    fn cell_of(cell_m: f64, x: f64, y: f64) -> (i64, i64) {
        // Saturating casts: far-away points share the edge cells (still correct, just slower).
        ((x / cell_m).floor() as i64, (y / cell_m).floor() as i64)
    }

    /// Calls `f(index)` for every point in the cells that intersect the box `[x - r, x + r] x
    /// [y - r, y + r]` (a superset of the points within distance `r`; the caller tests).
    pub fn for_each_near(&self, x: f64, y: f64, r: f64, mut f: impl FnMut(u32)) {
        if !(x.is_finite() && y.is_finite() && r.is_finite() && r >= 0.0) {
            return;
        }
        let (i0, j0) = Self::cell_of(self.cell_m, x - r, y - r);
        let (i1, j1) = Self::cell_of(self.cell_m, x + r, y + r);
        // A radius far above the cell size would visit many empty cells: cap the box at the
        // number of occupied cells' worth of lookups by falling back to every point.
        let n_cells = (i1 - i0 + 1).saturating_mul(j1 - j0 + 1);
        if n_cells > self.cells.len() as i64 * 4 + 16 {
            for &p in &self.order {
                f(p);
            }
            return;
        }
        for i in i0..=i1 {
            for j in j0..=j1 {
                if let Some(&(a, b)) = self.cells.get(&key(i, j)) {
                    for &p in &self.order[a as usize..b as usize] {
                        f(p);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_exactly_the_points_a_brute_force_finds() {
        let pts: Vec<(f64, f64)> = (0..400)
            .map(|i| {
                let a = i as f64 * 0.7;
                (
                    a.sin() * 50.0 + (i % 7) as f64,
                    a.cos() * 40.0 - (i % 5) as f64,
                )
            })
            .collect();
        let g = Grid::new(&pts, 3.0);
        for q in 0..50 {
            let (x, y) = ((q as f64 * 1.3).cos() * 45.0, (q as f64 * 0.9).sin() * 35.0);
            let r = 2.5;
            let mut near = Vec::new();
            g.for_each_near(x, y, r, |i| {
                let p = pts[i as usize];
                if (p.0 - x).hypot(p.1 - y) <= r {
                    near.push(i);
                }
            });
            near.sort_unstable();
            let brute: Vec<u32> = (0..pts.len() as u32)
                .filter(|&i| {
                    let p = pts[i as usize];
                    (p.0 - x).hypot(p.1 - y) <= r
                })
                .collect();
            assert_eq!(near, brute, "query {q}");
        }
    }
}
