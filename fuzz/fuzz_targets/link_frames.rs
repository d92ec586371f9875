//! Arbitrary bytes through kerf-link's frame decoder, both message decoders,
//! the sample decoder and the host's receiver: nothing may panic, and every
//! message that decodes encodes back to the same body.
#![no_main]

use kerf_link::codec::{Predictor, decode_samples};
use kerf_link::frame::{FrameDecoder, encode_frame};
use kerf_link::host::{HostLink, LinkOptions};
use kerf_link::wire::{BoardMsg, HostMsg};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut dec = FrameDecoder::new();
    dec.push(data, |frame| {
        let Ok(body) = frame else { return };
        if let Ok(m) = HostMsg::decode(body) {
            let mut again = Vec::new();
            m.encode(&mut again);
            assert_eq!(again, body, "{m:?} encodes differently");
            let mut wire = Vec::new();
            encode_frame(body, &mut wire).expect("a decoded body fits a frame");
        }
        if let Ok(m) = BoardMsg::decode(body) {
            let mut again = Vec::new();
            m.encode(&mut again);
            assert_eq!(again, body, "{m:?} encodes differently");
        }
    });
    // The same bytes as the residuals of a DATA frame, in every order.
    for order in 0..=4 {
        let mut p = Predictor::new(order, 3);
        let _ = decode_samples(
            &mut p,
            data,
            data.first().copied().unwrap_or(1).max(1),
            true,
            |_| {},
        );
    }
    // And as what a host hears from a board, mid-handshake.
    let mut host = HostLink::new(LinkOptions::default(), "fuzz", 1);
    host.hello(0);
    let mut out = Vec::new();
    host.poll(1, &mut out);
    host.receive(data, 2);
    host.poll(3, &mut out);
    // And while it waits for the inputs (version 2's INPUT_REQ), once a
    // version-2 board answered.
    let mut host = HostLink::new(LinkOptions::default(), "fuzz", 1);
    host.hello(0);
    host.poll(1, &mut out);
    let mut b = kerf_link::Board::new(kerf_link::BoardSpec::from_config(
        &kerf_config::Config::builtin(),
    ));
    b.receive(&out, 2);
    out.clear();
    host.receive(&b.take_output(), 3);
    if host.ask_inputs(4).is_ok() {
        host.poll(5, &mut out);
        host.receive(data, 6);
        host.poll(7, &mut out);
    }
});
