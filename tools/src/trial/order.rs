//! Counterbalancing (pure): Latin square, balanced Latin square (Williams), seeded random,
//! fixed; and the full schedule of trials it gives.
//!
//! The cells are condition × scenario (condition-major, as written). Participant p, repetition
//! r gets row (p + r·P) of the square (mod its row count), so repetitions also move rows.

use super::protocol::{OrderKind, Protocol};

/// Cyclic Latin square of order n: row i is (i + j) mod n.
pub fn latin_square(n: usize) -> Vec<Vec<usize>> {
    (0..n)
        .map(|i| (0..n).map(|j| (i + j) % n).collect())
        .collect()
}

/// Williams' balanced Latin square: every cell once per row and column, and every ordered pair
/// of different cells adjacent exactly once (n even: n rows) or exactly twice (n odd: the n
/// rows and their mirror images, 2n rows).
pub fn balanced_latin_square(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return Vec::new();
    }
    // First row 0, 1, n-1, 2, n-2, ...; row i adds i.
    let first: Vec<usize> = (0..n)
        .map(|j| {
            if j % 2 == 1 {
                j.div_ceil(2)
            } else {
                (n - j / 2) % n
            }
        })
        .collect();
    let mut rows: Vec<Vec<usize>> = (0..n)
        .map(|i| first.iter().map(|c| (c + i) % n).collect())
        .collect();
    if n % 2 == 1 {
        let mirrored: Vec<Vec<usize>> = rows
            .iter()
            .map(|r| r.iter().rev().copied().collect())
            .collect();
        rows.extend(mirrored);
    }
    rows
}

/// SplitMix64: a tiny, well-mixed generator; enough for a reproducible shuffle.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A Fisher–Yates shuffle of 0..n seeded by (seed, stream).
pub fn seeded_permutation(n: usize, seed: u64, stream: u64) -> Vec<usize> {
    let mut state = seed ^ stream.wrapping_mul(0xd1b5_4a32_d192_ed03);
    let mut v: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (splitmix64(&mut state) % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
    v
}

/// The order of cells 0..n for sequence number `row` (participant and repetition).
pub fn cell_order(kind: OrderKind, n: usize, row: usize, seed: u64) -> Vec<usize> {
    let pick = |square: Vec<Vec<usize>>| {
        let rows = square.len().max(1);
        square.into_iter().nth(row % rows).unwrap_or_default()
    };
    match kind {
        OrderKind::LatinSquare => pick(latin_square(n)),
        OrderKind::BalancedLatinSquare => pick(balanced_latin_square(n)),
        OrderKind::Random => seeded_permutation(n, seed, row as u64),
        OrderKind::Fixed => (0..n).collect(),
    }
}

/// One planned trial.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannedTrial {
    /// 0-based, unique in the protocol, in running order.
    pub trial_id: u32,
    /// Participant code.
    pub participant: String,
    /// Index into `Protocol::conditions`.
    pub condition: usize,
    /// Index into `Protocol::scenarios`.
    pub scenario: usize,
    /// 0-based repetition.
    pub repetition: u32,
    /// Position within the participant's sequence, 0-based.
    pub position: u32,
}

impl PlannedTrial {
    /// The trial's folder name under the participant's folder.
    pub fn folder_name(&self, p: &Protocol) -> String {
        format!(
            "trial-{:03}-{}-{}",
            self.trial_id, p.conditions[self.condition].name, p.scenarios[self.scenario].name
        )
    }
}

/// Every trial of the protocol in running order: participant by participant, each one's cells
/// in counterbalanced order, repetition by repetition.
pub fn schedule(p: &Protocol) -> Vec<PlannedTrial> {
    let ns = p.scenarios.len();
    let cells = p.conditions.len() * ns;
    let participants = p.participants.len();
    let mut out = Vec::new();
    for (pi, participant) in p.participants.iter().enumerate() {
        let mut position = 0;
        for rep in 0..p.repetitions {
            let row = pi + rep as usize * participants;
            for cell in cell_order(p.order, cells, row, p.seed) {
                out.push(PlannedTrial {
                    trial_id: out.len() as u32,
                    participant: participant.clone(),
                    condition: cell / ns,
                    scenario: cell % ns,
                    repetition: rep,
                    position,
                });
                position += 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_latin(sq: &[Vec<usize>], n: usize) -> bool {
        let rows_ok = sq.iter().all(|r| {
            let mut s = r.clone();
            s.sort_unstable();
            s == (0..n).collect::<Vec<_>>()
        });
        rows_ok
            && (0..n).all(|c| {
                let mut col: Vec<usize> = sq.iter().take(n).map(|r| r[c]).collect();
                col.sort_unstable();
                col == (0..n).collect::<Vec<_>>()
            })
    }

    #[test]
    fn latin_squares_are_latin() {
        for n in 1..9 {
            assert!(is_latin(&latin_square(n), n), "n={n}");
            assert!(is_latin(&balanced_latin_square(n), n), "n={n}");
        }
    }

    #[test]
    fn balanced_square_balances_first_order_carry_over() {
        for n in 2..10 {
            let sq = balanced_latin_square(n);
            let mut count = vec![vec![0; n]; n];
            for r in &sq {
                for w in r.windows(2) {
                    count[w[0]][w[1]] += 1;
                }
            }
            let want = if n % 2 == 0 { 1 } else { 2 };
            for (a, row) in count.iter().enumerate() {
                for (b, c) in row.iter().enumerate() {
                    assert_eq!(*c, if a == b { 0 } else { want }, "n={n} pair {a}->{b}");
                }
            }
        }
    }

    #[test]
    fn seeded_random_is_a_reproducible_permutation() {
        let a = seeded_permutation(8, 42, 3);
        assert_eq!(a, seeded_permutation(8, 42, 3));
        let mut s = a.clone();
        s.sort_unstable();
        assert_eq!(s, (0..8).collect::<Vec<_>>());
        assert_ne!(
            a,
            seeded_permutation(8, 43, 3),
            "another seed, another order"
        );
        assert_ne!(
            a,
            seeded_permutation(8, 42, 4),
            "another participant, another order"
        );
    }
}
