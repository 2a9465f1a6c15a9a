//! After a warm-up, the MLP's forward, backward and Adam step allocate nothing (the test binary
//! counts allocations with a wrapping global allocator).

use rand::SeedableRng;
use rl::adam::{Adam, AdamConfig};
use rl::mlp::{Activation, Init, Mlp, MlpConfig};
use support::alloc::{total_allocations, CountingAlloc};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn mlp_hot_path_allocates_nothing() {
    let cfg = MlpConfig::new(48, &[256, 128], 12, Activation::Tanh);
    let mut net: Mlp = Mlp::new(
        &cfg,
        Init::default(),
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    let b = 512;
    let x: Vec<f32> = (0..48 * b).map(|i| (i as f32 * 0.01).sin()).collect();
    let go = vec![1e-3f32; 12 * b];
    let mut grads = vec![0.0f32; net.num_params()];
    let mut gx = vec![0.0f32; x.len()];
    let mut adam = Adam::new(net.num_params(), AdamConfig::default());
    let mut ws = net.workspace(b);
    let mut run = |net: &mut Mlp, ws: &mut rl::mlp::MlpWorkspace| {
        for batch in [b, b / 2, 7] {
            net.forward(ws, &x[..48 * batch]).unwrap();
            net.backward(
                ws,
                &go[..12 * batch],
                &mut grads,
                Some(&mut gx[..48 * batch]),
            )
            .unwrap();
            adam.step(net.params_mut(), &grads);
        }
    };
    run(&mut net, &mut ws); // warm-up
    let (mut sa, mut sb) = ([0.0f32; 256], [0.0f32; 256]);
    let before = total_allocations();
    for _ in 0..3 {
        run(&mut net, &mut ws);
        net.forward_one(&x[..48], &mut sa, &mut sb).unwrap();
    }
    let after = total_allocations();
    assert_eq!(after - before, 0, "allocations in the hot path");
}
