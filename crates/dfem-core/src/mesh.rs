//! Meshes the engine's users need: the projectile disk of quads.

use crate::math::Vec2;

/// A quad mesh of the disk of `radius` (m) about `centre`: an O-grid with a
/// central square of half-size `radius / 2` split into `n x n` cells and a ring of
/// `n / 4` layers and `4 n` sectors out to the circle, `n = 4 * 2^level`. Level 0
/// gives 32 quads (16 + 16), like the reference study's projectile; each level
/// quadruples the count. The boundary is the regular `4n`-gon inscribed in the
/// circle. Returns node coordinates and counter-clockwise quads.
pub fn disk(centre: Vec2, radius: f64, level: u32) -> (Vec<Vec2>, Vec<[usize; 4]>) {
    let n = 4usize << level;
    let layers = n / 4;
    let a = 0.5 * radius;
    let mut nodes = Vec::new();
    let mut quads = Vec::new();
    // Central grid.
    let grid = |i: usize, j: usize| j * (n + 1) + i;
    for j in 0..=n {
        for i in 0..=n {
            nodes.push(centre + Vec2::new(-a + 2.0 * a * i as f64 / n as f64, -a + 2.0 * a * j as f64 / n as f64));
        }
    }
    for j in 0..n {
        for i in 0..n {
            quads.push([grid(i, j), grid(i + 1, j), grid(i + 1, j + 1), grid(i, j + 1)]);
        }
    }
    // Square perimeter, counter-clockwise from the lower-left corner.
    let mut perimeter = Vec::with_capacity(4 * n);
    for i in 0..n {
        perimeter.push(grid(i, 0));
    }
    for j in 0..n {
        perimeter.push(grid(n, j));
    }
    for i in (1..=n).rev() {
        perimeter.push(grid(i, n));
    }
    for j in (1..=n).rev() {
        perimeter.push(grid(0, j));
    }
    let m = perimeter.len();
    // Ring layers: blend from the square node to the circle node at a uniform angle
    // (the lower-left corner sits at -135 degrees).
    let mut ring = vec![perimeter.clone()];
    for layer in 1..=layers {
        let s = layer as f64 / layers as f64;
        let mut row = Vec::with_capacity(m);
        for (k, &p) in perimeter.iter().enumerate() {
            let theta = -0.75 * std::f64::consts::PI + 2.0 * std::f64::consts::PI * k as f64 / m as f64;
            let circle = centre + radius * Vec2::new(theta.cos(), theta.sin());
            nodes.push(nodes[p] * (1.0 - s) + circle * s);
            row.push(nodes.len() - 1);
        }
        ring.push(row);
    }
    for layer in 0..layers {
        let (inner, outer) = (&ring[layer], &ring[layer + 1]);
        for k in 0..m {
            let k1 = (k + 1) % m;
            quads.push([inner[k], outer[k], outer[k1], inner[k1]]);
        }
    }
    (nodes, quads)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::polygon_area;

    #[test]
    fn disk_has_32_quads_per_level_zero_and_the_inscribed_polygon_area() {
        for level in 0..3 {
            let (nodes, quads) = disk(Vec2::zeros(), 1.0, level);
            assert_eq!(quads.len(), 32 << (2 * level));
            let mut area = 0.0;
            for q in &quads {
                let p: Vec<Vec2> = q.iter().map(|&i| nodes[i]).collect();
                let a = polygon_area(&p);
                assert!(a > 0.0, "quad {q:?} is clockwise");
                area += a;
            }
            // Regular 4n-gon inscribed in the unit circle: (m/2) sin(2 pi / m).
            let m = (16usize << level) as f64;
            let expected = 0.5 * m * (2.0 * std::f64::consts::PI / m).sin();
            assert!((area - expected).abs() < 1e-12, "level {level}: {area} vs {expected}");
        }
    }
}
