//! The relay's per-fault message tally against a brute-force count of what `submit` returned:
//! every message handed over is counted in the window of its send time, with its fate (lost by the
//! link's loss model, dropped by a fault, or to or from a lost peer, including what was queued for
//! the peer when it was lost).

mod common;
use common::envelope;
use std::collections::BTreeMap;
use teleswarm_config::{Fault, LossModel, default_scenario};
use teleswarm_netem::{Relay, Submitted, WindowMessages};
use teleswarm_proto::{PeerId, SimTime};

#[test]
fn each_fault_window_counts_the_messages_sent_in_it_by_fate() {
    let mut s = default_scenario();
    s.network.uav_to_uav.loss = LossModel::Bernoulli { p: 0.1 };
    // Scenario order differs from time order: fault 0 opens the second window.
    s.faults = vec![
        Fault::Kill { peer: "uav3".into(), at_s: 1.2 },
        Fault::LinkDown { from: "uav1".into(), to: "uav2".into(), at_s: 0.3, until_s: Some(0.6) },
    ];
    let mut relay = Relay::new(&s).unwrap();
    let uavs: Vec<PeerId> = s.uav_ids().into_iter().map(PeerId::Uav).collect();
    let (kill_at, down_at) = (SimTime::from_millis(1200), SimTime::from_millis(300));
    let window = |t: SimTime| {
        if t >= kill_at {
            Some(0)
        } else if t >= down_at {
            Some(1)
        } else {
            None
        }
    };
    let mut expected = [WindowMessages::default(); 2];
    let mut queued_for_uav3: Vec<(SimTime, SimTime)> = Vec::new(); // (sent, due)
    let mut seq: BTreeMap<PeerId, u64> = BTreeMap::new();
    let mut out = Vec::new();
    for ms in 0..2000u64 {
        let now = SimTime::from_millis(ms);
        if now == kill_at {
            // What is still queued for uav3 is dropped when it is lost.
            for &(sent, _) in queued_for_uav3.iter().filter(|(_, due)| *due >= now) {
                expected[window(sent).unwrap()].to_lost_peer += 1;
            }
            relay.lose_peer(PeerId::Uav(3), now, now, 1, &uavs);
        }
        relay.deliver_due(now, &mut out);
        out.clear();
        if ms % 5 != 0 {
            continue;
        }
        for &i in &uavs {
            for &j in uavs.iter().filter(|&&j| j != i) {
                let n = seq.entry(i).or_insert(0);
                let verdict = relay.submit(j, envelope(i, *n, now));
                *n += 1;
                if j == PeerId::Uav(3)
                    && let Submitted::Queued { due } = verdict
                {
                    queued_for_uav3.push((now, due));
                }
                let Some(w) = window(now) else { continue };
                let e = &mut expected[w];
                e.sent += 1;
                match verdict {
                    Submitted::Queued { .. } => {}
                    Submitted::Lost => e.lost += 1,
                    Submitted::DroppedByFault => e.dropped_by_fault += 1,
                    Submitted::Rejected => e.to_lost_peer += 1,
                }
            }
        }
    }
    let got = relay.fault_messages();
    assert_eq!(got, expected);
    let (down, kill) = (got[1], got[0]);
    // 0.3 s of uav1 -> uav2 at 200 Hz is 60 messages, all dropped by the outage.
    assert_eq!(down.dropped_by_fault, 60);
    // Messages to uav3 sent before the kill but still in flight then count in the window of
    // their send time, the link-down one (delays reach 0.8 s).
    assert!(down.to_lost_peer > 0 && down.to_lost_peer < 8 * 160, "{down:?}");
    assert!(down.lost > 0 && kill.lost > 0, "the link's own loss model is counted too");
    // After the kill every message from or to uav3 is dropped: 8 per 5 ms for 0.8 s.
    assert_eq!(kill.to_lost_peer, 8 * 160, "{kill:?}");
    assert_eq!(kill.dropped_by_fault, 0);
}
