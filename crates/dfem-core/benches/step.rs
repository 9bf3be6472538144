//! Engine step benchmark: a dense bed of about 8,500 right triangles (legs 3 mm)
//! in a 0.32 m bin plus the projectile, at rest and loaded, on 1 and 2 threads;
//! phase shares, contacts per grain, peak memory, narrow-phase variants and the
//! cost of each effect. Writes `benchmarks/results/engine_step.json` and prints a table.
//!
//! Run: `cargo bench -p dfem-core --bench step` (add `-- --quick` for a short run).

use std::time::Instant;

use dfem_core::mesh;
use dfem_core::prelude::*;

const LEG: f64 = 3e-3;
const WIDTH: f64 = 0.32;

fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok()))
        .unwrap_or(0)
}

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmRSS")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok()))
        .unwrap_or(0)
}

/// A square tiling of the bin, each 3 mm cell split into two right triangles, shrunk by 1 %
/// about their centroids and turned by a small pseudo-random angle: a dense bed that
/// settles into contact within a few thousand steps. Plus the 32-quad disk above it.
fn bed(rows: usize) -> ModelDesc {
    let cols = (WIDTH / LEG).floor() as usize;
    let mut d = ModelDesc {
        materials: vec![
            Material { density: 2600.0, youngs_modulus: 7e9, poisson_ratio: 0.2 },
            Material { density: 2500.0, youngs_modulus: 4.5e9, poisson_ratio: 0.2 },
        ],
        ..Default::default()
    };
    let x0 = 0.5 * (WIDTH - cols as f64 * LEG);
    let mut seed = 1u64;
    let mut rand = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for j in 0..rows {
        for i in 0..cols {
            let (ox, oy) = (x0 + i as f64 * LEG, j as f64 * LEG + 1e-6);
            let c = [
                [Vec2::new(ox, oy), Vec2::new(ox + LEG, oy), Vec2::new(ox, oy + LEG)],
                [Vec2::new(ox + LEG, oy), Vec2::new(ox + LEG, oy + LEG), Vec2::new(ox, oy + LEG)],
            ];
            for tri in c {
                let centroid = (tri[0] + tri[1] + tri[2]) / 3.0;
                let a: f64 = 1e-5 * rand();
                let (co, si) = (a.cos(), a.sin());
                let base = d.nodes.len();
                for p in tri {
                    let r = (1.0 - 1e-5) * (p - centroid);
                    d.nodes.push(centroid + Vec2::new(co * r.x - si * r.y, si * r.x + co * r.y));
                }
                d.bodies.push(BodyDesc { material: 0, rigid: false, contact: true });
                d.triangles.push([base, base + 1, base + 2]);
                d.triangle_body.push(d.bodies.len() - 1);
            }
        }
    }
    let top = rows as f64 * LEG;
    let (nodes, quads) = mesh::disk(Vec2::new(0.5 * WIDTH, top + 0.5 * 16.15e-3 + 1e-4), 0.5 * 16.15e-3, 0);
    let base = d.nodes.len();
    d.nodes.extend(nodes);
    d.bodies.push(BodyDesc { material: 1, rigid: false, contact: true });
    for q in quads {
        d.quads.push(q.map(|i| i + base));
        d.quad_body.push(d.bodies.len() - 1);
    }
    d
}

fn simulation(desc: &ModelDesc, config: Config) -> Simulation {
    let model = Model::new(desc, &config).unwrap();
    let mut sim = Simulation::new(model, config).unwrap();
    sim.add_obstacle(Obstacle::half_plane("floor", Vec2::zeros(), Vec2::new(0.0, 1.0)).unwrap()).unwrap();
    sim.add_obstacle(Obstacle::half_plane("left", Vec2::zeros(), Vec2::new(1.0, 0.0)).unwrap()).unwrap();
    sim.add_obstacle(Obstacle::half_plane("right", Vec2::new(WIDTH, 0.0), Vec2::new(-1.0, 0.0)).unwrap()).unwrap();
    sim
}

struct Run {
    label: String,
    threads: usize,
    ns_per_grain_step: f64,
    points_per_grain: f64,
    pairs_per_grain: f64,
    shares: [f64; 6],
    ns_per_contact_narrow: f64,
    dt: f64,
    rebuilds: u64,
}

/// Runs `steps` steps and measures them; an engine failure is returned (the comparison
/// rows report it instead of stopping the benchmark).
fn measure(label: &str, sim: &mut Simulation, grains: usize, steps: u64, threads: usize) -> Result<Run, SimError> {
    let s0 = sim.stats();
    let t = Instant::now();
    let mut points = 0usize;
    let chunk = (steps / 10).max(1);
    let mut done = 0;
    while done < steps {
        sim.step(chunk)?;
        points += sim.stats().contact_points;
        done += chunk;
    }
    let wall = t.elapsed().as_secs_f64();
    let s1 = sim.stats();
    let times = [
        s1.times.elements - s0.times.elements,
        s1.times.broad_phase - s0.times.broad_phase,
        s1.times.narrow_phase - s0.times.narrow_phase,
        s1.times.scatter - s0.times.scatter,
        s1.times.integration - s0.times.integration,
        s1.times.ledger - s0.times.ledger,
    ];
    let total: f64 = times.iter().sum();
    let mean_points = points as f64 / (steps / chunk) as f64;
    Ok(Run {
        label: label.into(),
        threads,
        ns_per_grain_step: wall * 1e9 / (grains as f64 * steps as f64),
        points_per_grain: mean_points / grains as f64,
        pairs_per_grain: s1.pairs as f64 / grains as f64,
        shares: times.map(|x| x / total),
        ns_per_contact_narrow: times[2] * 1e9 / (mean_points.max(1.0) * steps as f64),
        dt: sim.dt(),
        rebuilds: s1.builds - s0.builds,
    })
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let steps: u64 = if quick { 200 } else { 2000 };
    let rows = 40;
    let desc = bed(rows);
    let grains = desc.triangles.len();
    let rss0 = rss_kb();
    // Settle into contact under gravity (shared by every measurement).
    let mut base = simulation(&desc, Config::default());
    base.step(if quick { 500 } else { 4000 }).unwrap();
    let settled = base.save_state();
    let mem_per_grain = (peak_rss_kb().saturating_sub(rss0)) as f64 * 1024.0 / grains as f64;
    // What the engine itself holds, by part (the peak above also has the model's
    // construction and the checkpoint).
    let engine_memory: Vec<(&str, f64)> = base.memory().into_iter().map(|(k, b)| (k, b as f64 / grains as f64)).collect();
    drop(base);

    let mut runs = vec![];
    let mut notes: Vec<String> = vec![];
    let scenarios: Vec<(&str, Vec2, NarrowPhase, Effects)> = vec![
        ("resting", Vec2::new(0.0, -9.81), NarrowPhase::Sat, Effects::default()),
        ("loaded (g x 50)", Vec2::new(0.0, -9.81 * 50.0), NarrowPhase::Sat, Effects::default()),
    ];
    for (label, g, narrow, effects) in &scenarios {
        for threads in [1, 2] {
            let mut cfg = Config::default();
            cfg.threads = threads;
            cfg.narrow_phase = *narrow;
            cfg.effects = *effects;
            let mut sim = simulation(&desc, cfg);
            sim.load_state(&settled, false).unwrap();
            sim.set_gravity(Schedule::constant(*g));
            if label.starts_with("loaded") {
                sim.step(steps / 2).unwrap(); // let the load build up
            }
            runs.push(measure(label, &mut sim, grains, steps, threads).expect("the default contact on the dense bed"));
        }
    }
    // Narrow phase: parry2d's general path on the loaded bed, 1 thread.
    {
        let mut cfg = Config::default();
        cfg.narrow_phase = NarrowPhase::Parry;
        let mut sim = simulation(&desc, cfg);
        sim.load_state(&settled, false).unwrap();
        sim.set_gravity(Schedule::constant(Vec2::new(0.0, -9.81 * 50.0)));
        // parry2d's manifolds are a comparison only: a failure is reported, not fatal.
        match sim.step(steps / 2).and_then(|()| measure("loaded, parry2d manifolds", &mut sim, grains, steps, 1)) {
            Ok(run) => runs.push(run),
            Err(e) => {
                println!("loaded, parry2d manifolds: stopped ({e})");
                notes.push(format!("parry2d manifolds on the loaded bed stopped: {e}"));
            }
        }
    }
    // Effects switched off one at a time (loaded bed, 1 thread).
    let offs: [(&str, fn(&mut Effects)); 6] = [
        ("loaded, friction off", |e| e.friction = false),
        ("loaded, contact damping off", |e| e.contact_damping = false),
        ("loaded, bulk viscosity off", |e| e.bulk_viscosity = false),
        ("loaded, hourglass off", |e| e.hourglass = false),
        ("loaded, energy ledger off", |e| e.energy_ledger = false),
        ("loaded, all optional terms off", |e| {
            *e = Effects { friction: false, contact_damping: false, bulk_viscosity: false, hourglass: false, gravity: true, energy_ledger: false }
        }),
    ];
    for (label, f) in offs {
        let mut cfg = Config::default();
        f(&mut cfg.effects);
        let mut sim = simulation(&desc, cfg);
        sim.load_state(&settled, false).unwrap();
        sim.set_gravity(Schedule::constant(Vec2::new(0.0, -9.81 * 50.0)));
        sim.step(steps / 2).unwrap();
        runs.push(measure(label, &mut sim, grains, steps, 1).expect("the dense bed with an effect off"));
    }

    println!("dense bed: {grains} grains + 32-quad disk, {steps} steps per row; peak memory {:.0} B/grain", mem_per_grain);
    let engine_total: f64 = engine_memory.iter().map(|p| p.1).sum();
    println!(
        "engine memory {engine_total:.0} B/grain: {}",
        engine_memory.iter().map(|(k, b)| format!("{k} {b:.0}")).collect::<Vec<_>>().join(", ")
    );
    println!(
        "{:<34} {:>3} {:>9} {:>8} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>9}",
        "scenario", "thr", "ns/gr-st", "pts/gr", "pair/gr", "elem", "broad", "narrow", "scat", "integ", "ledger", "ns/contact"
    );
    let mut json = String::from("{\n  \"grains\": ");
    json += &format!("{grains},\n  \"steps\": {steps},\n  \"peak_memory_bytes_per_grain\": {mem_per_grain:.0},\n");
    json += &format!(
        "  \"engine_memory_bytes_per_grain\": {{{}}},\n  \"runs\": [\n",
        engine_memory.iter().map(|(k, b)| format!("\"{k}\": {b:.0}")).collect::<Vec<_>>().join(", ")
    );
    for (k, r) in runs.iter().enumerate() {
        println!(
            "{:<34} {:>3} {:>9.1} {:>8.2} {:>7.2} {:>5.0}% {:>5.0}% {:>5.0}% {:>5.0}% {:>5.0}% {:>5.0}% {:>9.1}",
            r.label,
            r.threads,
            r.ns_per_grain_step,
            r.points_per_grain,
            r.pairs_per_grain,
            100.0 * r.shares[0],
            100.0 * r.shares[1],
            100.0 * r.shares[2],
            100.0 * r.shares[3],
            100.0 * r.shares[4],
            100.0 * r.shares[5],
            r.ns_per_contact_narrow
        );
        json += &format!(
            "    {{\"scenario\": \"{}\", \"threads\": {}, \"ns_per_grain_step\": {:.2}, \"contact_points_per_grain\": {:.3}, \"pairs_per_grain\": {:.3}, \"share\": {{\"elements\": {:.4}, \"broad_phase\": {:.4}, \"narrow_phase\": {:.4}, \"scatter\": {:.4}, \"integration\": {:.4}, \"ledger\": {:.4}}}, \"narrow_ns_per_contact_point\": {:.2}, \"dt\": {:.4e}, \"rebuilds\": {}}}{}\n",
            r.label, r.threads, r.ns_per_grain_step, r.points_per_grain, r.pairs_per_grain, r.shares[0], r.shares[1], r.shares[2], r.shares[3], r.shares[4], r.shares[5], r.ns_per_contact_narrow, r.dt, r.rebuilds,
            if k + 1 < runs.len() { "," } else { "" }
        );
    }
    json += "  ],\n  \"notes\": [";
    json += &notes.iter().map(|n| format!("\"{}\"", n.replace('"', "'"))).collect::<Vec<_>>().join(", ");
    json += "]\n}\n";
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks/results");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("engine_step.json"), json).unwrap();
    println!("wrote {}", dir.join("engine_step.json").display());
}
