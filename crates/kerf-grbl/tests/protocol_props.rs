//! Property tests of the protocol layer: realtime bytes anywhere never
//! corrupt lines; status reports always read back as written.

use kerf_grbl::realtime::Overrides;
use kerf_grbl::status::{Accessories, Position, ReportOptions};
use kerf_grbl::{
    Input, InputSplitter, MachineState, Realtime, Snapshot, StatusReport, StatusReporter,
};
use proptest::prelude::*;

fn line_text() -> impl Strategy<Value = String> {
    // Printable ASCII without the realtime characters ? ! ~.
    proptest::collection::vec(prop_oneof![Just(b' '), 0x22u8..=0x3e, 0x40u8..=0x7d], 0..60)
        .prop_map(|v| String::from_utf8(v).unwrap())
}

fn realtime() -> impl Strategy<Value = Realtime> {
    proptest::sample::select(Realtime::ALL.to_vec())
}

fn line_end() -> impl Strategy<Value = &'static [u8]> {
    prop_oneof![Just(&b"\n"[..]), Just(&b"\r"[..]), Just(&b"\r\n"[..])]
}

proptest! {
    #[test]
    fn realtime_bytes_anywhere_never_corrupt_lines(
        lines in proptest::collection::vec((line_text(), line_end()), 0..12),
        inserts in proptest::collection::vec((any::<proptest::sample::Index>(), realtime()), 0..30),
        chunk in 1usize..17,
    ) {
        // A CR line end followed by an empty line ended by LF reads as one CRLF:
        // give such lines a character so the expected lines are unambiguous.
        let mut lines = lines;
        for i in 1..lines.len() {
            if lines[i - 1].1 == b"\r" && lines[i].0.is_empty() {
                lines[i].0 = "X".into();
            }
        }
        let mut stream: Vec<u8> = Vec::new();
        for (text, end) in &lines {
            stream.extend_from_slice(text.as_bytes());
            stream.extend_from_slice(end);
        }
        let line_bytes = stream.len();
        // Insert realtime bytes at random positions, in order of position.
        let mut positions: Vec<(usize, Realtime)> =
            inserts.iter().map(|(i, r)| (i.index(stream.len() + 1), *r)).collect();
        positions.sort_by_key(|(p, _)| *p);
        let mut with_rt = Vec::new();
        let mut expected_rt = Vec::new();
        let mut next = positions.iter().peekable();
        for (i, b) in stream.iter().enumerate() {
            while let Some((p, r)) = next.peek() {
                if *p != i { break; }
                with_rt.push(r.byte());
                expected_rt.push(*r);
                next.next();
            }
            with_rt.push(*b);
        }
        for (_, r) in next {
            with_rt.push(r.byte());
            expected_rt.push(*r);
        }

        let mut splitter = InputSplitter::default();
        let mut out = Vec::new();
        for piece in with_rt.chunks(chunk) {
            splitter.feed(piece, &mut out);
        }
        let got_lines: Vec<String> = out.iter().filter_map(|i| match i {
            Input::Line { text, .. } => Some(text.clone()),
            _ => None,
        }).collect();
        let got_rt: Vec<Realtime> = out.iter().filter_map(|i| match i {
            Input::Realtime(r) => Some(*r),
            _ => None,
        }).collect();
        let expected_lines: Vec<String> = lines.iter().map(|(t, _)| t.clone()).collect();
        prop_assert_eq!(got_lines, expected_lines);
        prop_assert_eq!(got_rt, expected_rt);
        let bad = out.iter().filter(|i| matches!(i, Input::BadLine { .. })).count();
        prop_assert_eq!(bad, 0);
        let wire: usize = out.iter().map(Input::wire_bytes).sum();
        prop_assert_eq!(wire as u64 + splitter.discarded_bytes(), line_bytes as u64);
        prop_assert_eq!(splitter.partial_line_bytes(), 0);
    }

    #[test]
    fn arbitrary_bytes_never_lose_sync(
        garbage in proptest::collection::vec(any::<u8>(), 0..400),
        max in 5usize..64,
    ) {
        let config = kerf_grbl::SplitterConfig { max_line_bytes: max, ..Default::default() };
        let mut splitter = InputSplitter::new(config);
        let mut out = Vec::new();
        splitter.feed(&garbage, &mut out);
        // After any garbage, a line end and then a clean line come out clean.
        splitter.feed(b"\nG0 X1\n", &mut out);
        let last = out.last().cloned();
        prop_assert_eq!(last, Some(Input::Line { text: "G0 X1".into(), wire_bytes: 6 }));
        for i in &out {
            if let Input::Line { text, .. } = i {
                prop_assert!(text.len() <= max);
                prop_assert!(!text.contains(['\r', '\n', '\0']));
            }
        }
    }
}

fn state() -> impl Strategy<Value = MachineState> {
    prop_oneof![
        Just(MachineState::Idle),
        Just(MachineState::Run),
        any::<bool>().prop_map(|complete| MachineState::Hold { complete }),
        Just(MachineState::Jog),
        Just(MachineState::Alarm),
        (0u8..4).prop_map(MachineState::Door),
        Just(MachineState::Check),
        Just(MachineState::Home),
        Just(MachineState::Sleep),
    ]
}

fn coord() -> impl Strategy<Value = f64> {
    -5000.0f64..5000.0
}

proptest! {
    #[test]
    fn status_reports_have_grbls_shape_and_read_back(
        state in state(),
        mpos in [coord(), coord(), coord()],
        wco in [coord(), coord(), coord()],
        blocks in 0usize..16,
        bytes in 0usize..1025,
        line in proptest::option::of(1u32..10_000_000),
        feed in 0.0f64..100_000.0,
        rpm in 0.0f64..30_000.0,
        ov in (10u8..=200, prop_oneof![Just(25u8), Just(50), Just(100)], 10u8..=200),
        spindle in proptest::option::of(any::<bool>()),
        flood in any::<bool>(),
        mask in 0u8..4,
        reports in 1usize..40,
    ) {
        let snap = Snapshot {
            state,
            mpos_mm: mpos,
            wco_mm: wco,
            planner_blocks_free: blocks,
            rx_bytes_free: bytes,
            line_number: line,
            feed_mm_min: feed,
            spindle_rpm: rpm,
            overrides: Overrides { feed_pct: ov.0, rapid_pct: ov.1, spindle_pct: ov.2 },
            accessories: Accessories { spindle_cw: spindle, flood, mist: false },
            pins: Default::default(),
        };
        let options = ReportOptions::from_mask(mask, false);
        let mut reporter = StatusReporter::new();
        let mut saw_wco = false;
        let mut saw_ov = false;
        for i in 0..reports {
            let text = reporter.report(&snap, options);
            prop_assert!(text.starts_with('<') && text.ends_with(">\r\n"), "{}", text);
            prop_assert_eq!(text.matches("\r\n").count(), 1);
            for word in ["ok", "error", "ALARM", "Grbl"] {
                prop_assert!(!text.contains(word));
            }
            let r = StatusReport::parse(&text).unwrap();
            prop_assert_eq!(r.state, state);
            let expected_pos = if options.machine_position { mpos } else { std::array::from_fn(|k| mpos[k] - wco[k]) };
            let (got, is_machine) = match r.position { Position::Machine(p) => (p, true), Position::Work(p) => (p, false) };
            prop_assert_eq!(is_machine, options.machine_position);
            for k in 0..3 {
                let tol = 0.0005 + 1e-9;
                prop_assert!((got[k] - expected_pos[k]).abs() <= tol);
            }
            prop_assert_eq!(r.buffer, options.buffer_state.then_some((blocks, bytes)));
            prop_assert_eq!(r.line_number, line);
            let feed_tol = 0.5 + 1e-9;
            prop_assert!((r.feed_mm_min - feed).abs() <= feed_tol);
            prop_assert_eq!(i == 0, r.wco_mm.is_some() && !saw_wco);
            if i == 1 { prop_assert!(r.overrides.is_some()); }
            if let Some(o) = r.overrides { prop_assert_eq!(o, snap.overrides); saw_ov = true; }
            saw_wco |= r.wco_mm.is_some();
            // Fields appear in grbl's order.
            let names: Vec<&str> = text.trim_end().trim_matches(['<', '>']).split('|').skip(1)
                .map(|f| f.split(':').next().unwrap()).collect();
            let order = ["MPos", "WPos", "Bf", "Ln", "FS", "Pn", "WCO", "Ov", "A"];
            let idx: Vec<usize> = names.iter().map(|n| order.iter().position(|o| o == n).unwrap()).collect();
            prop_assert!(idx.windows(2).all(|w| w[0] < w[1]), "{:?}", names);
        }
        prop_assert!(saw_wco);
        prop_assert_eq!(saw_ov, reports >= 2);
    }
}
