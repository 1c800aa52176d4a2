//! How many heap allocations one `ethercrab` process-data cycle makes on the calling thread,
//! against the emulator (the figure behind the bridge's "no allocation per cycle" claim for
//! its EtherCAT transport, whose cycle is exactly this call with a prepared waker).

use arm_ecat_emu::executor::block_on;
use arm_ecat_emu::{runner, EmulatedSegment, EscConfig, SimpleAxis};
use arm_testkit::{count_allocations, CountingAllocator};
use ethercrab::std::ethercat_now;
use ethercrab::{MainDevice, MainDeviceConfig, PduStorage, Timeouts};
use std::future::Future;
use std::pin::pin;
use std::sync::Arc;
use std::task::{Context, Poll, Wake, Waker};
use std::time::Duration;

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

struct Unpark(std::thread::Thread);
impl Wake for Unpark {
    fn wake(self: Arc<Self>) {
        self.0.unpark();
    }
}

fn run_with<F: Future>(waker: &Waker, f: F) -> F::Output {
    let mut cx = Context::from_waker(waker);
    let mut f = pin!(f);
    loop {
        if let Poll::Ready(v) = f.as_mut().poll(&mut cx) {
            return v;
        }
        std::thread::park();
    }
}

/// After warm-up, a cycle (LRW + AL status checks, polled with a prepared waker) allocates
/// nothing on the cycle thread: the counter is thread-local, so the emulator's thread does not
/// count, and it would fail on the first allocation in any of 1000 cycles.
#[test]
fn an_ethercrab_cycle_does_not_allocate_on_the_cycle_thread() {
    type Storage = PduStorage<16, { PduStorage::element_size(1100) }>;
    let storage: &'static Storage = Box::leak(Box::new(Storage::new()));
    let (tx, rx, pdu_loop) = storage.try_split().expect("split");
    let seg = EmulatedSegment::new((0..6).map(|i| (EscConfig::default(), SimpleAxis::new(i))));
    let _emulator = runner::spawn_in_process(seg, tx, rx).expect("emulator");
    let md: &'static MainDevice<'static> = Box::leak(Box::new(MainDevice::new(
        pdu_loop,
        Timeouts {
            wait_loop_delay: Duration::from_micros(200),
            ..Timeouts::default()
        },
        MainDeviceConfig {
            dc_static_sync_iterations: 10,
            ..MainDeviceConfig::default()
        },
    )));
    let group = block_on(async {
        let g = md
            .init_single_group::<8, 256>(ethercat_now)
            .await
            .expect("init");
        g.into_op(md).await.expect("OP")
    });
    let waker = Waker::from(Arc::new(Unpark(std::thread::current())));
    for _ in 0..100 {
        run_with(&waker, group.tx_rx(md)).expect("warm-up cycle");
    }
    let cycles = 1000u64;
    let (wkc, n) = count_allocations(|| {
        (0..cycles)
            .map(|_| {
                run_with(&waker, group.tx_rx(md))
                    .expect("cycle")
                    .working_counter
            })
            .min()
    });
    assert_eq!(wkc, Some(18));
    eprintln!(
        "ethercrab tx_rx with 6 SubDevices: {n} allocations in {cycles} cycles ({:.2} per cycle)",
        n as f64 / cycles as f64
    );
    assert_eq!(n, 0, "allocations on the cycle thread");
}
