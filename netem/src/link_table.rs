//! The links' models by (source, destination): one row per source, indexed by
//! [`PeerId::order_key`], each row sorted by destination. The relay looks a link up for every
//! envelope sent and the lookahead for every declared link of every round; a row holds the few
//! links a peer uses (its listeners, its leader, the operator), so a lookup is a short binary
//! search, with no hashing and no tree. Rows come out in (source, destination) order, the order
//! every report lists links in.
//!
//! Each model also has an id, the place it was first stored at, which never changes: the relay
//! keeps a queued envelope's link id with it and counts its delivery there without a search.

use crate::LinkModel;
use teleswarm_proto::PeerId;

/// A link's place in its table, for as long as the table lives.
pub(crate) type LinkId = u32;

#[derive(Debug, Default)]
pub(crate) struct LinkTable {
    rows: Vec<Row>,
    /// Every model, by [`LinkId`].
    links: Vec<LinkModel>,
}

/// One source's links, and their destinations' keys apart: a search reads only the keys.
#[derive(Debug, Default)]
struct Row {
    to: Vec<usize>,
    ids: Vec<LinkId>,
}

fn key(p: PeerId) -> Option<usize> {
    (p != PeerId::Netem).then(|| p.order_key() as usize)
}

impl LinkTable {
    fn find(&self, from: PeerId, to: PeerId) -> Option<(usize, Result<usize, usize>)> {
        let (f, t) = (key(from)?, key(to)?);
        let keys = self.rows.get(f).map_or(&[][..], |r| r.to.as_slice());
        Some((f, keys.binary_search(&t)))
    }

    fn id(&self, from: PeerId, to: PeerId) -> Option<LinkId> {
        let (f, i) = self.find(from, to)?;
        i.ok().map(|i| self.rows[f].ids[i])
    }

    pub(crate) fn get(&self, from: PeerId, to: PeerId) -> Option<&LinkModel> {
        self.id(from, to).map(|id| &self.links[id as usize])
    }

    /// The link of id `id` (an id this table gave).
    pub(crate) fn by_id_mut(&mut self, id: LinkId) -> &mut LinkModel {
        &mut self.links[id as usize]
    }

    /// The link `from -> to` and its id, made by `make` if the table does not hold it (and it is
    /// not netem's).
    pub(crate) fn get_or_insert_with(
        &mut self,
        from: PeerId,
        to: PeerId,
        make: impl FnOnce() -> Option<LinkModel>,
    ) -> Option<(LinkId, &mut LinkModel)> {
        let (f, i) = self.find(from, to)?;
        let id = match i {
            Ok(i) => self.rows[f].ids[i],
            Err(i) => {
                let link = make()?;
                if self.rows.len() <= f {
                    self.rows.resize_with(f + 1, Row::default);
                }
                let id = LinkId::try_from(self.links.len()).expect("fewer than 2^32 links");
                let row = &mut self.rows[f];
                row.to.insert(i, link.to().order_key() as usize);
                row.ids.insert(i, id);
                self.links.push(link);
                id
            }
        };
        Some((id, &mut self.links[id as usize]))
    }

    pub(crate) fn insert(&mut self, link: LinkModel) {
        let (from, to) = (link.from(), link.to());
        let mut link = Some(link);
        if let Some((_, slot)) = self.get_or_insert_with(from, to, || link.take())
            && let Some(l) = link
        {
            *slot = l;
        }
    }

    /// Every link held, in (source, destination) order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = &LinkModel> + '_ {
        self.rows.iter().flat_map(|r| r.ids.iter().map(|&id| &self.links[id as usize]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DelayModel, LinkLoss, LossModel};
    use teleswarm_config::DelayProcess;

    fn link(from: PeerId, to: PeerId) -> LinkModel {
        let delay = DelayModel::new(&DelayProcess::Constant { value_s: 0.001 }, 0.001, 0).unwrap();
        LinkModel::from_parts(from, to, delay, LinkLoss::new(LossModel::None, 0).unwrap())
    }

    #[test]
    fn links_are_found_and_listed_in_source_destination_order() {
        let mut t = LinkTable::default();
        let pairs = [(5, 2), (0, 3), (5, 0), (2, 9), (0, 1), (5, 7)];
        let id = |k: u16| if k == 0 { PeerId::Operator } else { PeerId::Uav(k) };
        for &(a, b) in &pairs {
            t.insert(link(id(a), id(b)));
        }
        let listed: Vec<(PeerId, PeerId)> = t.iter().map(|l| (l.from(), l.to())).collect();
        let mut sorted: Vec<(PeerId, PeerId)> = pairs.iter().map(|&(a, b)| (id(a), id(b))).collect();
        sorted.sort();
        assert_eq!(listed, sorted);
        assert!(pairs.iter().all(|&(a, b)| t.get(id(a), id(b)).is_some_and(|l| l.to() == id(b))));
        assert!(t.get(id(2), id(5)).is_none() && t.get(PeerId::Netem, id(1)).is_none());
        assert!(t.get_or_insert_with(id(3), id(4), || None).is_none());
        // Ids stay with their links whatever was inserted before them in their row.
        for &(a, b) in &pairs {
            let (k, _) = t.get_or_insert_with(id(a), id(b), || None).expect("held");
            assert_eq!((t.by_id_mut(k).from(), t.by_id_mut(k).to()), (id(a), id(b)));
        }
    }
}
