//! [`SeqTracker`]: counts lost samples from the sequence numbers of each sender.
//!
//! Every sender numbers its messages +1 each; a jump from `a` to `b > a + 1` means `b − a − 1`
//! samples were lost (overwritten in the recorder's buffer, or never delivered). A number that
//! does not increase means the sender restarted: tracking starts again from it, nothing is
//! counted.

use std::collections::BTreeMap;

/// Lost-sample counter for one topic, keyed by sender.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SeqTracker {
    last: BTreeMap<u64, u64>,
    lost: u64,
    restarts: u64,
}

impl SeqTracker {
    /// A tracker that has seen nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Notes message `seq` of `sender`; returns how many samples were lost just before it.
    pub fn observe(&mut self, sender: u64, seq: u64) -> u64 {
        let lost = match self.last.get(&sender) {
            Some(&last) if seq > last => seq - last - 1,
            Some(_) => {
                self.restarts += 1;
                0
            }
            None => 0,
        };
        self.last.insert(sender, seq);
        self.lost += lost;
        lost
    }

    /// Samples lost so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Times a sender's numbering went back (a restarted process).
    pub fn restarts(&self) -> u64 {
        self.restarts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_count_the_missing_numbers_per_sender() {
        let mut sut = SeqTracker::new();
        assert_eq!(sut.observe(0, 5), 0, "the first number is the start");
        assert_eq!(sut.observe(0, 6), 0);
        assert_eq!(sut.observe(0, 9), 2);
        assert_eq!(sut.observe(1, 0), 0, "another sender has its own numbering");
        assert_eq!(sut.observe(1, 2), 1);
        assert_eq!(sut.lost(), 3);
    }

    #[test]
    fn a_restarted_sender_is_not_counted_as_loss() {
        let mut sut = SeqTracker::new();
        sut.observe(0, 100);
        assert_eq!(sut.observe(0, 0), 0);
        assert_eq!(sut.observe(0, 1), 0);
        assert_eq!((sut.lost(), sut.restarts()), (0, 1));
    }
}
