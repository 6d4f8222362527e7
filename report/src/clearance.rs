//! The signed distance from a point to an obstacle's surface (negative inside), in closed form for
//! the scenario's three primitives, so that the report needs no geometry library. The run's own
//! figure (`min_obstacle_clearance_m`) comes from parry3d; a test compares the two.

use teleswarm_config::{ObstacleSpec, ShapeSpec};

/// Signed distance from `p` to the surface of one primitive, m.
pub fn shape_distance(shape: &ShapeSpec, p: [f64; 3]) -> f64 {
    match *shape {
        ShapeSpec::Cuboid { center_m: c, half_extents_m: h } => {
            let q: [f64; 3] = std::array::from_fn(|k| (p[k] - c[k]).abs() - h[k]);
            let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
            let inside = q[0].max(q[1]).max(q[2]).min(0.0);
            outside + inside
        }
        ShapeSpec::Cylinder { center_m: c, radius_m: r, half_height_m: hh } => {
            // A vertical cylinder: a 2D box in (radial distance, height).
            let radial = (p[0] - c[0]).hypot(p[1] - c[1]) - r;
            let axial = (p[2] - c[2]).abs() - hh;
            radial.max(0.0).hypot(axial.max(0.0)) + radial.max(axial).min(0.0)
        }
        ShapeSpec::Ball { center_m: c, radius_m: r } => {
            ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt() - r
        }
    }
}

/// Clearance from `p` to the nearest obstacle: the minimum over every part of every obstacle
/// (`f64::INFINITY` without obstacles).
pub fn clearance(obstacles: &[ObstacleSpec], p: [f64; 3]) -> f64 {
    obstacles.iter().flat_map(|o| &o.parts).map(|s| shape_distance(s, p)).fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cuboid_measures_faces_edges_and_the_inside() {
        let b = ShapeSpec::Cuboid { center_m: [1.0, 0.0, 0.0], half_extents_m: [1.0, 2.0, 3.0] };
        assert_eq!(shape_distance(&b, [3.5, 0.0, 0.0]), 1.5); // off a face
        assert!((shape_distance(&b, [3.0, 3.0, 0.0]) - 2f64.sqrt()).abs() < 1e-15); // off an edge
        assert_eq!(shape_distance(&b, [1.0, 0.0, 0.0]), -1.0); // the centre: 1 m to the x faces
        assert_eq!(shape_distance(&b, [2.0, 0.0, 0.0]), 0.0); // on the surface
    }

    #[test]
    fn a_cylinder_stands_vertical() {
        let c = ShapeSpec::Cylinder { center_m: [0.0, 0.0, 1.0], radius_m: 0.5, half_height_m: 1.0 };
        assert_eq!(shape_distance(&c, [2.0, 0.0, 1.0]), 1.5); // beside it
        assert_eq!(shape_distance(&c, [0.0, 0.0, 3.0]), 1.0); // above it
        assert!((shape_distance(&c, [1.5, 0.0, 3.0]) - 2f64.sqrt()).abs() < 1e-15); // off the rim
        assert_eq!(shape_distance(&c, [0.0, 0.0, 1.0]), -0.5); // the axis
    }

    #[test]
    fn a_ball_and_the_nearest_of_several() {
        let ball = ShapeSpec::Ball { center_m: [0.0; 3], radius_m: 1.0 };
        assert_eq!(shape_distance(&ball, [0.0, 3.0, 0.0]), 2.0);
        let far = ShapeSpec::Ball { center_m: [10.0, 0.0, 0.0], radius_m: 1.0 };
        let obstacles = [ObstacleSpec { name: "o".into(), flux: 1.0, parts: vec![far, ball] }];
        assert_eq!(clearance(&obstacles, [0.0, 3.0, 0.0]), 2.0);
        assert_eq!(clearance(&[], [0.0; 3]), f64::INFINITY);
    }
}
