//! Spreading per-track work over `threads` OS threads with `std::thread::scope`, in contiguous
//! chunks (one per thread, the calling thread taking the first), so results keep the input
//! order and no thread pool or extra dependency is needed. Below [`MIN_ITEMS_PER_THREAD`] items
//! per thread the work runs on the calling thread: spawning costs tens of microseconds.

/// Fewest items per thread worth spawning for.
pub const MIN_ITEMS_PER_THREAD: usize = 256;

/// How many threads to use for `n` items with at most `threads`.
pub fn threads_for(n: usize, threads: usize) -> usize {
    threads.max(1).min(n / MIN_ITEMS_PER_THREAD).max(1)
}

/// `f(index, &item)` for every item, results in order.
pub fn map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(usize, &T) -> R + Sync,
) -> Vec<R> {
    let mut parts = map_chunks(items, threads, |start, chunk| {
        chunk
            .iter()
            .enumerate()
            .map(|(i, t)| f(start + i, t))
            .collect::<Vec<R>>()
    });
    if parts.len() == 1 {
        return parts.pop().unwrap_or_default();
    }
    parts.into_iter().flatten().collect()
}

/// `f(index of the chunk's first item, chunk)` for each of the contiguous chunks the items are
/// spread over (one per thread), results in order: per-chunk work without a result per item.
pub fn map_chunks<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(usize, &[T]) -> R + Sync,
) -> Vec<R> {
    let k = threads_for(items.len(), threads);
    if k == 1 {
        return vec![f(0, items)];
    }
    let chunk = items.len().div_ceil(k);
    let f = &f;
    std::thread::scope(|s| {
        let mut chunks = items.chunks(chunk).enumerate();
        let first = chunks.next();
        let handles: Vec<_> = chunks
            .map(|(ci, c)| s.spawn(move || f(ci * chunk, c)))
            .collect();
        let mut out: Vec<R> = Vec::with_capacity(k);
        if let Some((_, c)) = first {
            out.push(f(0, c));
        }
        for h in handles {
            match h.join() {
                Ok(r) => out.push(r),
                Err(p) => std::panic::resume_unwind(p),
            }
        }
        out
    })
}

/// `f(index, &mut item)` for every item.
pub fn for_each_mut<T: Send>(items: &mut [T], threads: usize, f: impl Fn(usize, &mut T) + Sync) {
    let k = threads_for(items.len(), threads);
    if k == 1 {
        items.iter_mut().enumerate().for_each(|(i, t)| f(i, t));
        return;
    }
    let chunk = items.len().div_ceil(k);
    let f = &f;
    std::thread::scope(|s| {
        let mut chunks = items.chunks_mut(chunk).enumerate();
        let first = chunks.next();
        for (ci, c) in chunks {
            s.spawn(move || {
                c.iter_mut()
                    .enumerate()
                    .for_each(|(i, t)| f(ci * chunk + i, t))
            });
        }
        if let Some((_, c)) = first {
            c.iter_mut().enumerate().for_each(|(i, t)| f(i, t));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_and_for_each_keep_order_and_indices_with_any_thread_count() {
        let items: Vec<u64> = (0..1000).collect();
        for threads in [1, 2, 3, 8] {
            let out = map(&items, threads, |i, &x| (i as u64) * 1000 + x);
            assert_eq!(out, (0..1000).map(|x| x * 1001).collect::<Vec<_>>());
            let mut v = items.clone();
            for_each_mut(&mut v, threads, |i, x| *x += i as u64);
            assert_eq!(v, (0..1000).map(|x| 2 * x).collect::<Vec<_>>());
        }
    }
}
