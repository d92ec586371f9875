//! Arbitrary input to the reference board, once it runs a stream: nothing may
//! panic. With the first byte odd, the rest is a list of message bodies
//! (separated by 0xfe) sent as well-formed frames, so the fuzzer reaches the
//! board's message handling and its executor, not only its CRC check. With
//! bit 1 of the first byte set the probe is armed (EVENT kind 6) before
//! the rest comes, against a plane the samples may cross (version 2).
#![no_main]

use kerf_link::board::{AxisLimits, Board, BoardSpec};
use kerf_link::frame::encode_frame;
use kerf_link::wire::{Axes, BoardEvent, ConfigMsg, HostMsg, ProbeMode, Units, VERSION};
use libfuzzer_sys::fuzz_target;

fn board() -> Board {
    let axis = Some(AxisLimits {
        travel_mm: [-200.0, 200.0],
        max_accel_mm_s2: 2000.0,
        max_step_rate_hz: 250_000.0,
    });
    Board::new(BoardSpec {
        name: "fuzz".into(),
        buffer_samples: 256,
        period_min_s: 1e-4,
        period_max_s: 0.1,
        reorder_frames: 8,
        axes: [axis, axis, axis, None, None, None],
        ack_interval_s: 0.01,
        version: VERSION,
        probe: Some(kerf_config::ProbeSurface {
            plane_z_mm: Some(-1.0),
            box_mm: None,
        }),
        digital_inputs: 4,
        analog_inputs: 2,
    })
}

fn frame(msg: &HostMsg<'_>, out: &mut Vec<u8>) {
    let mut body = Vec::new();
    msg.encode(&mut body);
    encode_frame(&body, out).expect("handshake frames are small");
}

fuzz_target!(|data: &[u8]| {
    let mut b = board();
    let mut wire = Vec::new();
    frame(
        &HostMsg::Hello {
            nonce: 1,
            version_min: VERSION,
            version_max: VERSION,
        },
        &mut wire,
    );
    frame(
        &HostMsg::Config(ConfigMsg {
            nonce: 2,
            version: VERSION,
            period_s: 0.001,
            units: Units::Quantised { bits: 16 },
            order: 3,
            watchdog_ms: 50,
            axis_ids: Axes::from_slice(&[0, 1, 2]),
            steps_per_mm: Axes::from_slice(&[800.0, 800.0, 800.0]),
        }),
        &mut wire,
    );
    frame(
        &HostMsg::Start {
            nonce: 3,
            epoch: 1,
            prefill: 4,
            start: Axes::from_slice(&[0, 0, 0]),
        },
        &mut wire,
    );
    if data.first().is_some_and(|m| m & 2 == 2) {
        frame(
            &HostMsg::Event {
                epoch: 1,
                seq: 0,
                before_index: 0,
                event: BoardEvent::Probe {
                    mode: if data.first().is_some_and(|m| m & 4 == 4) {
                        ProbeMode::Loss
                    } else {
                        ProbeMode::Contact
                    },
                },
            },
            &mut wire,
        );
    }
    b.receive(&wire, 0);
    let mut now = 1000u64;
    let mut feed = |b: &mut Board, bytes: &[u8]| {
        b.receive(bytes, now);
        for _ in 0..4 {
            now += 1000;
            let _ = b.tick(now);
        }
        let _ = b.take_output();
        let _ = b.take_applied();
    };
    match data.split_first() {
        Some((mode, rest)) if mode & 1 == 1 => {
            for body in rest.split(|&x| x == 0xfe) {
                let mut w = Vec::new();
                if encode_frame(body, &mut w).is_ok() {
                    feed(&mut b, &w);
                }
            }
        }
        _ => {
            for chunk in data.chunks(97) {
                feed(&mut b, chunk);
            }
        }
    }
    // Let whatever stream it has run out (an underrun hold, the end, a fault).
    for _ in 0..400 {
        now += 1000;
        let _ = b.tick(now);
    }
});
