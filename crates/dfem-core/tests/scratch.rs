mod common;
use common::*;
use dfem_core::prelude::*;
#[test]
fn scratch() {
    let r = 8.075e-3;
    let mut s = SceneBuilder::new();
    let d = s.disk(Vec2::new(0.0, r + 1e-5), r, 0, true);
    s.interaction(0.0, 0.2);
    let mut c = Config::default(); c.effects.gravity = false;
    let mut sim = s.build(c);
    sim.add_obstacle(floor(0.0)).unwrap();
    sim.set_body_velocity(d, Vec2::new(0.0, -1.0), 0.0).unwrap();
    for _ in 0..40 { sim.step(1).unwrap(); }
}
