//! The worker pool every eval command runs its seeded jobs on.

use crate::EvalError;

/// Runs `work(index, job)` on each of `jobs` over `threads` worker threads (≥ 1, at most one per
/// job), results in job order. Each job is seeded, so results do not depend on the
/// thread count. A job whose worker died is an [`EvalError::NoData`] about `what`.
pub fn run_parallel<J: Sync, R: Send>(
    jobs: &[J],
    threads: usize,
    what: &str,
    work: &(dyn Fn(usize, &J) -> Result<R, EvalError> + Sync),
) -> Vec<Result<R, EvalError>> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<Option<Result<R, EvalError>>>> =
        std::sync::Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1).min(jobs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    let r = work(i, job);
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(r);
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .map(|r| {
            r.unwrap_or_else(|| {
                Err(EvalError::NoData {
                    what: what.to_string(),
                    message: "a worker thread did not finish".to_string(),
                })
            })
        })
        .collect()
}
