//! Segments and the segment graph of one trajectory (paper: Figures 3 and 4).

use crate::cuts::Cuts;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Largest number of segments `|A|` a [`SegmentGraph`] accepts (each segment costs a few
/// dozen bytes in the graph and in every per-segment vector of the E-step). Above it,
/// [`SegmentGraph::new`] returns [`Error::TooManySegments`]; use a maximum span.
pub const MAX_SEGMENTS: usize = 100_000_000;

/// A segment `s_{i,j}`, identified by the indices `i = start < j = end` of its two cut points
/// in `c_0 = 0 < c_1 < … < c_N < c_{N+1} = T - 1` (not by sample indices: see
/// [`SegmentGraph::rows`]).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Segment {
    /// Index `i` of the cut point the segment starts at.
    pub start: usize,
    /// Index `j > i` of the cut point the segment ends at.
    pub end: usize,
}

impl Segment {
    /// The segment `s_{start,end}` (not validated: [`SegmentGraph::index`] tells whether a
    /// graph holds it).
    pub const fn new(start: usize, end: usize) -> Self {
        Self { start, end }
    }

    /// `c_s` of Eq. 8: the number of candidate cuts strictly inside the segment, which it
    /// skips (`end - start - 1`).
    pub const fn skipped(&self) -> usize {
        self.end.saturating_sub(self.start + 1)
    }
}

/// All segments `A` of one trajectory (paper: Figures 3 and 4): every `s_{i,j}` with
/// `0 ≤ i < j ≤ N + 1`, or, with a maximum span `L`, those that skip at most `L` candidate
/// cuts (`j - i - 1 ≤ L`). Without a maximum span `|A| = (N+1)(N+2)/2`; with one the graph
/// is banded and `|A| ≤ (N+1)(L+1)`.
///
/// Segments are kept in a fixed order, by start and then by end; every per-segment vector of
/// this crate (log-factors, priors, `α`) follows it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SegmentGraph {
    cuts: Cuts,
    points: Vec<usize>,
    max_span: Option<usize>,
    /// Effective span: `min(L, N)`.
    span: usize,
    segments: Vec<Segment>,
    /// `offsets[i]`: index of the first segment starting at cut point `i`; `N + 3` entries.
    offsets: Vec<usize>,
}

/// Number of segments of a graph with `n` interior cuts and an effective span `span ≤ n`,
/// in `u128` so that it cannot overflow.
fn segment_count(n: usize, span: usize) -> u128 {
    let starts = n as u128 + 1;
    let width = span as u128 + 1;
    (starts - width + 1) * width + width * (width - 1) / 2
}

impl SegmentGraph {
    /// The graph of all segments between the cut points of `cuts`; with `max_span = Some(L)`
    /// only segments that skip at most `L` candidate cuts (`Some(0)`: only segments between
    /// consecutive cut points, a single segmentation). `None` keeps all segments.
    ///
    /// # Errors
    /// [`Error::TooManySegments`] when the graph would hold more than [`MAX_SEGMENTS`]
    /// segments.
    pub fn new(cuts: Cuts, max_span: Option<usize>) -> Result<Self> {
        let n = cuts.count();
        let span = max_span.map_or(n, |l| l.min(n));
        let count = segment_count(n, span);
        if count > MAX_SEGMENTS as u128 {
            return Err(Error::TooManySegments {
                cuts: n,
                max_span,
                segments: usize::try_from(count).unwrap_or(usize::MAX),
                max: MAX_SEGMENTS,
            });
        }
        let count = count as usize;
        let mut segments = Vec::with_capacity(count);
        let mut offsets = Vec::with_capacity(n + 3);
        for start in 0..=n + 1 {
            offsets.push(segments.len());
            let last = (start + 1 + span).min(n + 1);
            segments.extend((start + 1..=last).map(|end| Segment { start, end }));
        }
        offsets.push(segments.len());
        debug_assert_eq!(segments.len(), count);
        let points = cuts.points();
        Ok(Self {
            cuts,
            points,
            max_span,
            span,
            segments,
            offsets,
        })
    }

    /// The candidate cuts the graph was built from.
    pub fn cuts(&self) -> &Cuts {
        &self.cuts
    }

    /// The maximum span `L` the graph was built with (`None`: all segments).
    pub fn max_span(&self) -> Option<usize> {
        self.max_span
    }

    /// Number of cut points `N + 2`, end points included.
    pub fn point_count(&self) -> usize {
        self.points.len()
    }

    /// All segments, ordered by start and then by end.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Number of segments `|A|`.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Always false: every graph holds at least the segment `s_{0,1}`.
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// Position of `segment` in [`Self::segments`], `None` when the graph does not hold it
    /// (`start ≥ end`, `end > N + 1`, or a span above the maximum). O(1).
    pub fn index(&self, segment: Segment) -> Option<usize> {
        let Segment { start, end } = segment;
        if start >= end || end >= self.points.len() || end - start - 1 > self.span {
            return None;
        }
        Some(self.offsets[start] + (end - start - 1))
    }

    /// Indices (in graph order) of the segments that start at cut point `start`; the segment
    /// at `range.start + o` ends at cut point `start + 1 + o`. Empty for `start ≥ N + 1`.
    ///
    /// # Panics
    /// When `start > N + 1`.
    pub fn starting_at(&self, start: usize) -> Range<usize> {
        self.offsets[start]..self.offsets[start + 1]
    }

    /// Cut-point indices `i` of the segments `s_{i,end}` that end at cut point `end`
    /// (empty for `end = 0`).
    pub fn starts_ending_at(&self, end: usize) -> Range<usize> {
        end.saturating_sub(self.span + 1)..end
    }

    /// `(c_start, c_end)`: the sample indices of the segment's first and last sample, both
    /// inclusive — the samples of its *shape* (the ProMP projection, Eq. 1). Consecutive
    /// segments share their cut sample.
    ///
    /// # Panics
    /// When `segment.end > N + 1`.
    pub fn rows(&self, segment: Segment) -> (usize, usize) {
        (self.points[segment.start], self.points[segment.end])
    }

    /// The samples a segment's *likelihood* scores: `c_start..c_end`, and `c_start..c_end + 1`
    /// for a segment ending at the trajectory's last sample (`end = N + 1`). Along any
    /// segmentation every sample `0..T` is scored exactly once.
    ///
    /// # Panics
    /// When `segment.end > N + 1`.
    pub fn scored_rows(&self, segment: Segment) -> Range<usize> {
        let (first, last) = self.rows(segment);
        if segment.end + 1 == self.points.len() {
            first..last + 1
        } else {
            first..last
        }
    }

    /// The samples a translation-invariant segment's likelihood scores: `c_start + 1 ..= c_end`,
    /// each relative to the segment's first sample `c_start` (which is zero by construction
    /// and so not scored; see `docs/conventions.md`, "Scored rows"). Along any segmentation every
    /// sample `1..T` is scored exactly once.
    ///
    /// # Panics
    /// When `segment.end > N + 1`.
    pub fn relative_scored_rows(&self, segment: Segment) -> Range<usize> {
        let (first, last) = self.rows(segment);
        first + 1..last + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph(len: usize, interior: Vec<usize>, max_span: Option<usize>) -> SegmentGraph {
        SegmentGraph::new(Cuts::new(len, interior).unwrap(), max_span).unwrap()
    }

    /// Independent listing: every pair `i < j` filtered by the span, sorted.
    fn listed(n: usize, max_span: Option<usize>) -> Vec<Segment> {
        let mut all = Vec::new();
        for start in 0..=n + 1 {
            for end in 0..=n + 1 {
                if start < end && max_span.is_none_or(|l| end - start - 1 <= l) {
                    all.push(Segment { start, end });
                }
            }
        }
        all.sort();
        all
    }

    #[test]
    fn segments_counts_order_and_index() {
        for n in 0..9 {
            let interior: Vec<usize> = (1..=n).map(|k| 2 * k).collect();
            for max_span in [None, Some(0), Some(1), Some(2), Some(5), Some(40)] {
                let g = graph(2 * n + 3, interior.clone(), max_span);
                let expected = listed(n, max_span);
                assert_eq!(g.segments(), &expected[..], "n {n} span {max_span:?}");
                if max_span.is_none_or(|l| l >= n) {
                    assert_eq!(g.len(), (n + 1) * (n + 2) / 2);
                }
                for (k, &s) in g.segments().iter().enumerate() {
                    assert_eq!(g.index(s), Some(k));
                    assert_eq!(s.skipped(), s.end - s.start - 1);
                    assert!(g.starting_at(s.start).contains(&k));
                    assert!(g.starts_ending_at(s.end).contains(&s.start));
                }
                for end in 0..=n + 1 {
                    let starts: Vec<usize> = expected
                        .iter()
                        .filter(|s| s.end == end)
                        .map(|s| s.start)
                        .collect();
                    assert_eq!(g.starts_ending_at(end).collect::<Vec<_>>(), starts);
                }
                assert_eq!(g.index(Segment::new(1, 1)), None);
                assert_eq!(g.index(Segment::new(2, 1)), None);
                assert_eq!(g.index(Segment::new(0, n + 2)), None);
            }
        }
    }

    #[test]
    fn span_excludes_long_segments() {
        let g = graph(20, vec![3, 6, 9, 12], Some(1));
        assert_eq!(g.index(Segment::new(0, 2)), Some(1));
        assert_eq!(g.index(Segment::new(0, 3)), None);
        // Banded count: (N + 1 - L)(L + 1) + L(L + 1)/2 with N = 4, L = 1.
        assert_eq!(g.len(), 4 * 2 + 1);
    }

    #[test]
    fn rows_and_scored_rows_partition_the_trajectory() {
        let g = graph(12, vec![2, 5, 9], None);
        assert_eq!(g.rows(Segment::new(1, 3)), (2, 9));
        assert_eq!(g.scored_rows(Segment::new(1, 3)), 2..9);
        assert_eq!(g.scored_rows(Segment::new(2, 4)), 5..12);
        assert_eq!(g.relative_scored_rows(Segment::new(0, 1)), 1..3);
        // Segmentation 0-1-3-4: rows 0..2, 2..9, 9..12.
        let mut rows: Vec<usize> = [(0, 1), (1, 3), (3, 4)]
            .iter()
            .flat_map(|&(a, b)| g.scored_rows(Segment::new(a, b)))
            .collect();
        assert_eq!(rows, (0..12).collect::<Vec<_>>());
        rows = [(0, 1), (1, 3), (3, 4)]
            .iter()
            .flat_map(|&(a, b)| g.relative_scored_rows(Segment::new(a, b)))
            .collect();
        assert_eq!(rows, (1..12).collect::<Vec<_>>());
    }

    #[test]
    fn too_many_segments_is_an_error() {
        let n = 20_000;
        let cuts = Cuts::new(n + 2, (1..=n).collect()).unwrap();
        assert!(matches!(
            SegmentGraph::new(cuts.clone(), None),
            Err(Error::TooManySegments {
                segments: 200_030_001,
                ..
            })
        ));
        assert_eq!(
            SegmentGraph::new(cuts, Some(3)).unwrap().len(),
            4 * n + 4 - 6
        );
    }
}
