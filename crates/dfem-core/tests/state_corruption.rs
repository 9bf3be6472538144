//! Damaged checkpoints: every single-byte corruption and every truncation of a
//! saved state is refused with an error (the checksum, a count that cannot fit,
//! a non-finite value), never a panic or a huge allocation; the intact state
//! still restores bit for bit.
mod common;
use common::*;
use dfem_core::prelude::*;
use dfem_core::state::crc32;

/// Four grains on a floor, a disk pressed onto them: a state with contact history.
fn scene() -> Simulation {
    let mut s = SceneBuilder::new();
    for i in 0..4 {
        s.grain(right_triangle(Vec2::new(1e-3 + 4e-3 * i as f64, 1e-6), 3e-3, 0.0), false);
    }
    s.disk(Vec2::new(8e-3, 3.2e-3 + 4.1e-3), 4e-3, 0, false);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(floor(0.0)).unwrap();
    sim.set_gravity(Schedule::constant(Vec2::new(0.0, -2000.0)));
    sim.set_body_velocity(4, Vec2::new(0.2, -0.5), 0.0).unwrap();
    sim
}

fn saved() -> (Vec<u8>, Simulation) {
    let mut sim = scene();
    sim.step(400).unwrap();
    assert!(sim.stats().contact_points > 0, "the state must hold contacts");
    (sim.save_state(), sim)
}

#[test]
fn crc32_is_zlibs() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(crc32(b""), 0);
}

#[test]
fn every_flipped_byte_is_refused_and_the_intact_state_restores() {
    let (bytes, original) = saved();
    let mut refused = 0;
    for pattern in [0x01u8, 0x80, 0xff] {
        for i in 0..bytes.len() {
            let mut bad = bytes.clone();
            bad[i] ^= pattern;
            let mut sim = scene();
            match sim.load_state(&bad, false) {
                Err(e) => {
                    assert!(!e.message.is_empty());
                    refused += 1;
                }
                Ok(()) => panic!("byte {i} ^ {pattern:#04x} of {} was accepted", bytes.len()),
            }
        }
    }
    assert_eq!(refused, 3 * bytes.len());
    let mut sim = scene();
    sim.load_state(&bytes, false).unwrap();
    assert_eq!(sim.positions(), original.positions());
    assert_eq!(sim.save_state(), bytes);
}

#[test]
fn every_truncation_and_extension_is_refused() {
    let (bytes, _) = saved();
    for n in 0..bytes.len() {
        assert!(scene().load_state(&bytes[..n], false).is_err(), "truncated to {n} bytes and accepted");
    }
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0; 8]);
    assert!(scene().load_state(&longer, false).unwrap_err().message.contains("trailing"));
}

/// Rewrites the count at `at` (u64) and the trailing checksum, so only the count checks can refuse.
fn with_count(bytes: &[u8], at: usize, count: u64) -> Vec<u8> {
    let mut b = bytes.to_vec();
    b[at..at + 8].copy_from_slice(&count.to_le_bytes());
    let body = b.len() - 4;
    let crc = crc32(&b[..body]);
    b[body..].copy_from_slice(&crc.to_le_bytes());
    b
}

#[test]
fn huge_counts_are_refused_before_anything_is_allocated() {
    let (bytes, _) = saved();
    let sim = scene();
    let n = sim.positions().len();
    // Header: magic 8, version 4, three counts, two fingerprints, time, step, dt, stable, depth.
    let nodes_end = 8 + 4 + 3 * 8 + 2 * 8 + 5 * 8 + 48 * n;
    // Then the rigid set: the body count and the number of rigid bodies (none here).
    let (bodies_at, rigid_set_at) = (nodes_end, nodes_end + 8);
    let rigid_count_at = nodes_end + 16;
    let pairs_count_at = rigid_count_at + 8 + 22 * 8; // no rigid bodies: the 9 + 13 ledger values follow
    for count in [u64::MAX, 1 << 60, 70_093_866_270_720 / 9, 1 << 32] {
        for at in [bodies_at, rigid_set_at, rigid_count_at, pairs_count_at] {
            let err = scene().load_state(&with_count(&bytes, at, count), false).unwrap_err();
            let want = match at {
                a if a == pairs_count_at => "contact pairs cannot fit",
                a if a == bodies_at => "bodies, the model has",
                a if a == rigid_set_at => "rigid bodies of",
                _ => "rigid bodies",
            };
            assert!(err.message.contains(want), "count {count} at byte {at}: {}", err.message);
        }
    }
}

#[test]
fn non_finite_positions_are_refused_even_with_a_valid_checksum() {
    let (bytes, _) = saved();
    let first_x = 8 + 4 + 3 * 8 + 2 * 8 + 5 * 8;
    for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut b = bytes.clone();
        b[first_x..first_x + 8].copy_from_slice(&v.to_le_bytes());
        let body = b.len() - 4;
        let crc = crc32(&b[..body]);
        b[body..].copy_from_slice(&crc.to_le_bytes());
        let err = scene().load_state(&b, false).unwrap_err();
        assert!(err.message.contains("node position") && err.message.contains("finite"), "{}", err.message);
    }
}

#[test]
fn an_unchecked_version_3_state_is_still_read_and_never_crashes() {
    let (bytes, original) = saved();
    // Version 7 holds each history point's overlap and its change (16 bytes after its
    // key and elongation); version 6 the rigid set after the nodes (16 bytes without rigid
    // bodies); version 5 ends with the measured contact limit (8 bytes); 4 with the CRC-32 (4).
    let n = scene().positions().len();
    let nodes_end = 8 + 4 + 3 * 8 + 2 * 8 + 5 * 8 + 48 * n;
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
    let rigid_at = nodes_end + 16;
    let history_at = rigid_at + 8 + 48 * u64_at(rigid_at) + 8 * (9 + 13);
    let mut v3 = [&bytes[..nodes_end], &bytes[nodes_end + 16..history_at + 8]].concat();
    let mut at = history_at + 8;
    for _ in 0..u64_at(history_at) {
        let points = bytes[at + 8] as usize;
        v3.extend_from_slice(&bytes[at..at + 9]);
        at += 9;
        for _ in 0..points {
            v3.extend_from_slice(&bytes[at..at + 17]);
            at += 33;
        }
    }
    assert_eq!(at, bytes.len() - 12, "the history ends where the contact limit begins");
    v3[8..12].copy_from_slice(&3u32.to_le_bytes());
    let mut sim = scene();
    sim.load_state(&v3, false).unwrap();
    assert_eq!(sim.positions(), original.positions());
    // Without a checksum a flipped byte may load (a different but finite state) or be
    // refused; it must never panic or abort.
    for i in 0..v3.len() {
        let mut bad = v3.clone();
        bad[i] ^= 0xff;
        let _ = scene().load_state(&bad, false);
    }
}
