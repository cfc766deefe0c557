//! What a wait between two threads costs on this machine (issue 30): a ping-pong of one
//! word between two threads, each waiting for the other's store by spinning, then by
//! parking (std's futex-backed park/unpark). Half a round trip is what one sector pays
//! when it waits for a neighbour that is ready at once; the park figure is the price of a
//! wait that gave up spinning. No dependencies:
//!   rustc -O --edition 2021 perf/wait_cost.rs -o target/wait_cost && target/wait_cost
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

fn spin(rounds: u64) -> f64 {
    let word = Arc::new(AtomicU64::new(0));
    let w = word.clone();
    let other = std::thread::spawn(move || {
        for k in 0..rounds {
            while w.load(Ordering::Acquire) != 2 * k + 1 {
                std::hint::spin_loop();
            }
            w.store(2 * k + 2, Ordering::Release);
        }
    });
    let t0 = Instant::now();
    for k in 0..rounds {
        word.store(2 * k + 1, Ordering::Release);
        while word.load(Ordering::Acquire) != 2 * k + 2 {
            std::hint::spin_loop();
        }
    }
    let s = t0.elapsed().as_secs_f64();
    other.join().unwrap();
    s / rounds as f64
}

fn park(rounds: u64) -> f64 {
    let word = Arc::new(AtomicU64::new(0));
    let main = std::thread::current();
    let w = word.clone();
    let other = std::thread::spawn(move || {
        for k in 0..rounds {
            while w.load(Ordering::Acquire) != 2 * k + 1 {
                std::thread::park();
            }
            w.store(2 * k + 2, Ordering::Release);
            main.unpark();
        }
    });
    let t = other.thread().clone();
    let t0 = Instant::now();
    for k in 0..rounds {
        word.store(2 * k + 1, Ordering::Release);
        t.unpark();
        while word.load(Ordering::Acquire) != 2 * k + 2 {
            std::thread::park();
        }
    }
    let s = t0.elapsed().as_secs_f64();
    other.join().unwrap();
    s / rounds as f64
}

fn main() {
    for _ in 0..3 {
        let s = spin(1_000_000);
        let p = park(100_000);
        println!(
            "round trip: spinning {:.0} ns, parking {:.0} ns (one wait: {:.0} ns, {:.0} ns)",
            s * 1e9,
            p * 1e9,
            s * 0.5e9,
            p * 0.5e9
        );
    }
}
