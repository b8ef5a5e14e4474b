//! Two halves of a job on two threads: the one copy of the scoped-thread join that the p-k
//! sweep's rows, the verification's first-order roots and the exact FRF tables use. Each half
//! is computed alone, so the results do not depend on the split or on the thread count.

/// `(left(), right())`, with `right` on a scoped thread of its own while `left` runs on this
/// one; a panic in `right` resumes here.
pub fn join<A, B: Send>(left: impl FnOnce() -> A, right: impl FnOnce() -> B + Send) -> (A, B) {
    std::thread::scope(|scope| {
        let handle = scope.spawn(right);
        let a = left();
        match handle.join() {
            Ok(b) => (a, b),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_returns_both_halves_in_order() {
        let v: Vec<u32> = (0..10).collect();
        let (lo, hi) = v.split_at(4);
        let (a, b) = join(|| lo.iter().sum::<u32>(), || hi.iter().sum::<u32>());
        assert_eq!((a, b), (6, 39));
    }

    #[test]
    #[should_panic(expected = "right half")]
    fn a_panic_on_the_other_thread_resumes_here() {
        let _ = join(|| 1, || -> u32 { panic!("right half") });
    }
}
