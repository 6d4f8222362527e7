//! The bookkeeping of netem's negotiation proxies: each request's query leaves the way the link
//! decides (forwarded, dropped), each reply returns on the query of the request it answers, and
//! the counts say what happened. The query handle is a plain number here, so the test can see
//! which query each reply went back on.

use teleswarm_netem::proxy::{Delivery, Proxies, QueryCounts, Route};
use teleswarm_proto::PeerId;

const LEADER: PeerId = PeerId::Uav(1);
const MEMBER: PeerId = PeerId::Uav(3);

#[test]
fn a_prepare_is_forwarded_and_its_vote_returns_on_the_prepares_query() {
    let mut p: Proxies<u32> = Proxies::default();
    let prepare = (LEADER, 7);
    p.hold(prepare, Route::Request(70));
    assert!(matches!(p.deliver(prepare), Delivery::Forward));
    // The member's vote comes back through the forwarded query and crosses the return link.
    let vote = (MEMBER, 12);
    p.hold(vote, Route::Reply { answers: prepare });
    // The forwarded query ends after its reply: that does not end the leader's query.
    p.forward_ended(prepare, true);
    match p.deliver(vote) {
        Delivery::Reply(q) => assert_eq!(q, 70, "the vote goes back on the prepare's query"),
        _ => panic!("the vote must be a reply"),
    }
    assert_eq!(p.counts(), QueryCounts { requests: 1, forwarded: 1, replied: 1, unanswered: 0, dropped: 0 });
}

#[test]
fn a_commit_has_no_reply_and_plain_envelopes_are_published() {
    let mut p: Proxies<u32> = Proxies::default();
    let commit = (LEADER, 9);
    p.hold(commit, Route::Request(90));
    p.hold((MEMBER, 1), Route::Publish);
    assert!(matches!(p.deliver((MEMBER, 1)), Delivery::Publish));
    assert!(matches!(p.deliver(commit), Delivery::Forward));
    p.forward_ended(commit, false);
    // A second end (or an end of something never forwarded) changes nothing.
    p.forward_ended(commit, false);
    p.forward_ended((LEADER, 99), false);
    assert_eq!(p.counts(), QueryCounts { requests: 1, forwarded: 1, replied: 0, unanswered: 1, dropped: 0 });
}

#[test]
fn lost_requests_and_lost_replies_end_the_senders_query() {
    let mut p: Proxies<u32> = Proxies::default();
    // The link loses the prepare: it is never forwarded.
    p.hold((LEADER, 1), Route::Request(10));
    p.drop_undelivered((LEADER, 1));
    assert!(matches!(p.deliver((LEADER, 1)), Delivery::Publish), "nothing is held for it any more");
    // The prepare arrives, the vote is lost on the way back: the leader's query is gone too, so
    // a late delivery of the same key would not find it.
    p.hold((LEADER, 2), Route::Request(20));
    assert!(matches!(p.deliver((LEADER, 2)), Delivery::Forward));
    p.hold((MEMBER, 5), Route::Reply { answers: (LEADER, 2) });
    p.drop_undelivered((MEMBER, 5));
    p.hold((MEMBER, 6), Route::Reply { answers: (LEADER, 2) });
    assert!(matches!(p.deliver((MEMBER, 6)), Delivery::Publish), "the leader's query ended with the lost vote");
    // Dropping a plain envelope is no query's business.
    p.hold((MEMBER, 7), Route::Publish);
    p.drop_undelivered((MEMBER, 7));
    assert_eq!(p.counts(), QueryCounts { requests: 2, forwarded: 1, replied: 0, unanswered: 0, dropped: 2 });
}

#[test]
fn replies_pair_with_their_own_requests_when_several_are_open() {
    let mut p: Proxies<u32> = Proxies::default();
    // Two prepares to two members (and a retry to the first), forwarded in one tick.
    for (seq, q) in [(1, 100), (2, 200), (3, 300)] {
        p.hold((LEADER, seq), Route::Request(q));
        assert!(matches!(p.deliver((LEADER, seq)), Delivery::Forward));
    }
    p.hold((PeerId::Uav(4), 1), Route::Reply { answers: (LEADER, 2) });
    p.hold((MEMBER, 1), Route::Reply { answers: (LEADER, 3) });
    p.forward_ended((LEADER, 1), false);
    let back: Vec<u32> = [(MEMBER, 1), (PeerId::Uav(4), 1)]
        .into_iter()
        .map(|k| match p.deliver(k) {
            Delivery::Reply(q) => q,
            _ => panic!("{k:?} is a reply"),
        })
        .collect();
    assert_eq!(back, vec![300, 200]);
    assert_eq!(p.counts(), QueryCounts { requests: 3, forwarded: 3, replied: 2, unanswered: 1, dropped: 0 });
}
