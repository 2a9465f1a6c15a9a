//! MLP correctness: gradients against central finite differences (f64) and against candle
//! (f64 and f32), Adam against candle's AdamW, initialization invariants, safetensors files.

#![allow(clippy::needless_range_loop)] // finite differences index parameters

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::optim::{AdamW, Optimizer, ParamsAdamW};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rl::adam::{Adam, AdamConfig};
use rl::mlp::{Activation, Init, Mlp, MlpConfig};
use rl::scalar::Scalar;

fn config(act: Activation, out_act: Activation) -> MlpConfig {
    MlpConfig {
        input: 5,
        hidden: vec![7, 6],
        output: 3,
        activation: act,
        output_activation: out_act,
    }
}

fn random_vec(rng: &mut ChaCha8Rng, n: usize, scale: f64) -> Vec<f64> {
    (0..n)
        .map(|_| scale * (2.0 * rng.random::<f64>() - 1.0))
        .collect()
}

/// Loss `L = sum(c .* out)` so that dL/dout = c.
fn loss<T: Scalar>(net: &Mlp<T>, x: &[T], c: &[T]) -> f64 {
    let mut ws = net.workspace(4);
    let out = net.forward(&mut ws, x).unwrap();
    out.iter().zip(c).map(|(o, c)| o.f64() * c.f64()).sum()
}

fn rel_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt();
    let norm: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    assert!(
        diff <= tol * norm.max(1e-12),
        "{what}: |a-b|/|b| = {}",
        diff / norm
    );
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (y.abs() + 0.05 * scale) + 1e-14,
            "{what}[{i}]: {x} vs {y}"
        );
    }
}

#[test]
fn gradients_match_finite_differences() {
    for act in Activation::ALL {
        for out_act in [Activation::Identity, Activation::Tanh, Activation::Softsign] {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            let cfg = config(act, out_act);
            let mut net: Mlp<f64> = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
            // Non-zero biases so every path is exercised.
            for r in 0..net.num_layers() {
                let range = net.bias_range(r);
                let vals = random_vec(&mut rng, range.len(), 0.3);
                net.params_mut()[range].copy_from_slice(&vals);
            }
            let b = 4;
            let x = random_vec(&mut rng, 5 * b, 1.5);
            let c = random_vec(&mut rng, 3 * b, 1.0);
            let mut ws = net.workspace(b);
            net.forward(&mut ws, &x).unwrap();
            let mut grads = vec![0.0; net.num_params()];
            let mut gx = vec![0.0; x.len()];
            net.backward(&mut ws, &c, &mut grads, Some(&mut gx))
                .unwrap();

            let h = 1e-6;
            let mut fd = vec![0.0; net.num_params()];
            for i in 0..net.num_params() {
                let p0 = net.params()[i];
                net.params_mut()[i] = p0 + h;
                let lp = loss(&net, &x, &c);
                net.params_mut()[i] = p0 - h;
                let lm = loss(&net, &x, &c);
                net.params_mut()[i] = p0;
                fd[i] = (lp - lm) / (2.0 * h);
            }
            rel_close(&grads, &fd, 1e-5, &format!("{act:?}/{out_act:?} params"));
            let mut fdx = vec![0.0; x.len()];
            for i in 0..x.len() {
                let mut xp = x.clone();
                xp[i] += h;
                let mut xm = x.clone();
                xm[i] -= h;
                fdx[i] = (loss(&net, &xp, &c) - loss(&net, &xm, &c)) / (2.0 * h);
            }
            rel_close(&gx, &fdx, 1e-5, &format!("{act:?}/{out_act:?} input"));
        }
    }
}

fn candle_act(t: &Tensor, act: Activation) -> Tensor {
    match act {
        Activation::Identity => t.clone(),
        Activation::Elu => t.elu(1.0).unwrap(),
        Activation::Tanh => t.tanh().unwrap(),
        Activation::LeakyRelu => candle_nn::ops::leaky_relu(t, 0.01).unwrap(),
        Activation::Softsign => (t / (t.abs().unwrap() + 1.0).unwrap()).unwrap(),
    }
}

struct CandleNet {
    vars: Vec<(Var, Var)>,
}

impl CandleNet {
    fn from_mlp<T: Scalar>(net: &Mlp<T>, dtype: DType) -> Self {
        let dev = Device::Cpu;
        let sizes = net.config().sizes();
        let p: Vec<f64> = net.params().iter().map(|v| v.f64()).collect();
        let vars = (0..net.num_layers())
            .map(|l| {
                let w = Tensor::from_slice(&p[net.weight_range(l)], (sizes[l + 1], sizes[l]), &dev)
                    .unwrap()
                    .to_dtype(dtype)
                    .unwrap();
                let b = Tensor::from_slice(&p[net.bias_range(l)], sizes[l + 1], &dev)
                    .unwrap()
                    .to_dtype(dtype)
                    .unwrap();
                (Var::from_tensor(&w).unwrap(), Var::from_tensor(&b).unwrap())
            })
            .collect();
        CandleNet { vars }
    }

    fn forward(&self, x: &Tensor, cfg: &MlpConfig) -> Tensor {
        let n = self.vars.len();
        let mut h = x.clone();
        for (l, (w, b)) in self.vars.iter().enumerate() {
            let z = h
                .matmul(&w.as_tensor().t().unwrap())
                .unwrap()
                .broadcast_add(b.as_tensor())
                .unwrap();
            let act = if l + 1 == n {
                cfg.output_activation
            } else {
                cfg.activation
            };
            h = candle_act(&z, act);
        }
        h
    }

    fn flat_grads(&self, g: &candle_core::backprop::GradStore) -> Vec<f64> {
        let mut out = Vec::new();
        for (w, b) in &self.vars {
            for t in [w, b] {
                let gt = g.get(t.as_tensor()).unwrap();
                out.extend(
                    gt.flatten_all()
                        .unwrap()
                        .to_dtype(DType::F64)
                        .unwrap()
                        .to_vec1::<f64>()
                        .unwrap(),
                );
            }
        }
        out
    }

    fn flat_params(&self) -> Vec<f64> {
        let mut out = Vec::new();
        for (w, b) in &self.vars {
            for t in [w, b] {
                out.extend(
                    t.as_tensor()
                        .flatten_all()
                        .unwrap()
                        .to_dtype(DType::F64)
                        .unwrap()
                        .to_vec1::<f64>()
                        .unwrap(),
                );
            }
        }
        out
    }
}

fn compare_with_candle<T: Scalar>(dtype: DType, tol: f64) {
    for act in Activation::ALL {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let cfg = MlpConfig {
            input: 9,
            hidden: vec![32, 24],
            output: 4,
            activation: act,
            output_activation: Activation::Identity,
        };
        let mut net: Mlp<T> = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
        for r in 0..net.num_layers() {
            let range = net.bias_range(r);
            let vals: Vec<T> = random_vec(&mut rng, range.len(), 0.3)
                .into_iter()
                .map(T::of)
                .collect();
            net.params_mut()[range].copy_from_slice(&vals);
        }
        let b = 64;
        let x64 = random_vec(&mut rng, 9 * b, 2.0);
        let c64 = random_vec(&mut rng, 4 * b, 1.0);
        let x: Vec<T> = x64.iter().map(|&v| T::of(v)).collect();
        let c: Vec<T> = c64.iter().map(|&v| T::of(v)).collect();

        let mut ws = net.workspace(b);
        let out: Vec<f64> = net
            .forward(&mut ws, &x)
            .unwrap()
            .iter()
            .map(|v| v.f64())
            .collect();
        let mut grads = vec![T::of(0.0); net.num_params()];
        let mut gx = vec![T::of(0.0); x.len()];
        net.backward(&mut ws, &c, &mut grads, Some(&mut gx))
            .unwrap();

        let cn = CandleNet::from_mlp(&net, dtype);
        let dev = Device::Cpu;
        let xv = Var::from_tensor(
            &Tensor::from_slice(&x64, (b, 9), &dev)
                .unwrap()
                .to_dtype(dtype)
                .unwrap(),
        )
        .unwrap();
        let ct = Tensor::from_slice(&c64, (b, 4), &dev)
            .unwrap()
            .to_dtype(dtype)
            .unwrap();
        let y = cn.forward(xv.as_tensor(), &cfg);
        let l = (&y * &ct).unwrap().sum_all().unwrap();
        let g = l.backward().unwrap();
        let y_ref: Vec<f64> = y
            .flatten_all()
            .unwrap()
            .to_dtype(DType::F64)
            .unwrap()
            .to_vec1()
            .unwrap();
        rel_close(&out, &y_ref, tol, &format!("{act:?} output"));
        let g_ref = cn.flat_grads(&g);
        let g_ours: Vec<f64> = grads.iter().map(|v| v.f64()).collect();
        rel_close(&g_ours, &g_ref, tol, &format!("{act:?} param grads"));
        let gx_ref: Vec<f64> = g
            .get(xv.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_dtype(DType::F64)
            .unwrap()
            .to_vec1()
            .unwrap();
        let gx_ours: Vec<f64> = gx.iter().map(|v| v.f64()).collect();
        rel_close(&gx_ours, &gx_ref, tol, &format!("{act:?} input grads"));
    }
}

#[test]
fn gradients_match_candle_f64() {
    compare_with_candle::<f64>(DType::F64, 1e-10);
}

/// The fast f32 kernels and f32 GEMMs agree with candle's f32 to 1e-5 relative.
#[test]
fn gradients_match_candle_f32() {
    compare_with_candle::<f32>(DType::F32, 1e-5);
}

#[test]
fn adam_matches_candle_adamw() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cfg = MlpConfig::new(4, &[8], 2, Activation::Tanh);
    let mut net: Mlp<f64> = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
    let cn = CandleNet::from_mlp(&net, DType::F64);
    let params = ParamsAdamW {
        lr: 0.01,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.0,
    };
    let vars: Vec<Var> = cn
        .vars
        .iter()
        .flat_map(|(w, b)| [w.clone(), b.clone()])
        .collect();
    let mut opt = AdamW::new(vars, params).unwrap();
    let mut adam = Adam::new(
        net.num_params(),
        AdamConfig {
            lr: 0.01,
            ..AdamConfig::default()
        },
    );
    let b = 16;
    let x = random_vec(&mut rng, 4 * b, 1.0);
    let c = random_vec(&mut rng, 2 * b, 1.0);
    let dev = Device::Cpu;
    let xt = Tensor::from_slice(&x, (b, 4), &dev).unwrap();
    let ctt = Tensor::from_slice(&c, (b, 2), &dev).unwrap();
    let mut ws = net.workspace(b);
    let mut grads = vec![0.0; net.num_params()];
    for _ in 0..5 {
        let out = net.forward(&mut ws, &x).unwrap().to_vec();
        // L = 0.5 * sum((out - c)^2), dL/dout = out - c.
        let go: Vec<f64> = out.iter().zip(&c).map(|(o, c)| o - c).collect();
        net.backward(&mut ws, &go, &mut grads, None).unwrap();
        adam.step(net.params_mut(), &grads);

        let y = cn.forward(&xt, &cfg);
        let l = ((&y - &ctt).unwrap().sqr().unwrap().sum_all().unwrap() * 0.5).unwrap();
        opt.backward_step(&l).unwrap();
    }
    rel_close(
        net.params(),
        &cn.flat_params(),
        1e-10,
        "params after 5 Adam steps",
    );
}

#[test]
fn orthogonal_init_is_orthogonal_and_seeded() {
    let cfg = MlpConfig::new(6, &[10], 3, Activation::Elu);
    let init = Init::Orthogonal {
        hidden_gain: 2.0,
        output_gain: 0.5,
    };
    let a: Mlp<f64> = Mlp::new(&cfg, init, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let b: Mlp<f64> = Mlp::new(&cfg, init, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let c: Mlp<f64> = Mlp::new(&cfg, init, &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    // Layer 0 is [10, 6]: columns orthogonal with norm gain; layer 1 is [3, 10]: rows.
    let w0 = &a.params()[a.weight_range(0)];
    for i in 0..6 {
        for j in 0..6 {
            let d: f64 = (0..10).map(|r| w0[r * 6 + i] * w0[r * 6 + j]).sum();
            let e = if i == j { 4.0 } else { 0.0 };
            assert!((d - e).abs() < 1e-10, "W0^T W0 [{i},{j}] = {d}");
        }
    }
    let w1 = &a.params()[a.weight_range(1)];
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..10).map(|k| w1[i * 10 + k] * w1[j * 10 + k]).sum();
            let e = if i == j { 0.25 } else { 0.0 };
            assert!((d - e).abs() < 1e-10, "W1 W1^T [{i},{j}] = {d}");
        }
    }
    assert!(a.params()[a.bias_range(0)].iter().all(|&v| v == 0.0));
    // Scaled normal: empirical std of a wide layer near gain/sqrt(fan_in).
    let wide = MlpConfig::new(100, &[400], 1, Activation::Elu);
    let n: Mlp<f64> = Mlp::new(
        &wide,
        Init::ScaledNormal {
            hidden_gain: 1.0,
            output_gain: 1.0,
        },
        &mut ChaCha8Rng::seed_from_u64(5),
    )
    .unwrap();
    let w = &n.params()[n.weight_range(0)];
    let var = w.iter().map(|v| v * v).sum::<f64>() / w.len() as f64;
    assert!((var.sqrt() - 0.1).abs() < 0.003, "std {}", var.sqrt());
}

#[test]
fn safetensors_round_trip_and_errors() {
    let dir = std::env::temp_dir().join(format!("rl-mlp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("net.safetensors");
    let cfg = MlpConfig {
        output_activation: Activation::Softsign,
        ..MlpConfig::new(6, &[32, 32], 1, Activation::Softsign)
    };
    let net: Mlp = Mlp::new(&cfg, Init::Uniform, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    net.save(&path).unwrap();
    let back: Mlp = Mlp::load(&path).unwrap();
    assert_eq!(net, back);
    let x: Vec<f32> = (0..60).map(|i| (i as f32 * 0.37).sin()).collect();
    let (mut w1, mut w2) = (net.workspace(10), back.workspace(10));
    let (a, b) = (
        net.forward(&mut w1, &x).unwrap().to_vec(),
        back.forward(&mut w2, &x).unwrap().to_vec(),
    );
    assert_eq!(
        a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    // A third-party reader (candle) sees PyTorch-layout tensors.
    let tensors = candle_core::safetensors::load(&path, &Device::Cpu).unwrap();
    let w0 = &tensors["layers.0.weight"];
    assert_eq!(w0.dims(), &[32, 6]);
    assert_eq!(
        w0.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        net.params()[net.weight_range(0)].to_vec()
    );

    let bytes = std::fs::read(&path).unwrap();
    // Truncated.
    let trunc = dir.join("trunc.safetensors");
    std::fs::write(&trunc, &bytes[..bytes.len() - 10]).unwrap();
    let e = Mlp::<f32>::load(&trunc).unwrap_err().to_string();
    assert!(
        e.contains("trunc.safetensors") && e.contains("not a valid"),
        "{e}"
    );
    // A flipped bit in the data.
    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 5] ^= 0x10;
    let corrupt = dir.join("corrupt.safetensors");
    std::fs::write(&corrupt, &bad).unwrap();
    let e = Mlp::<f32>::load(&corrupt).unwrap_err().to_string();
    assert!(e.contains("checksum"), "{e}");
    // Missing file.
    let e = Mlp::<f32>::load(&dir.join("nope.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.safetensors") && e.contains("read"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn wrong_sizes_are_errors_not_panics() {
    let cfg = MlpConfig::new(3, &[4], 2, Activation::Elu);
    let net: Mlp = Mlp::new(&cfg, Init::default(), &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let mut ws = net.workspace(2);
    assert!(net.forward(&mut ws, &[0.0; 5]).is_err());
    let mut g = vec![0.0; net.num_params()];
    assert!(net.backward(&mut ws, &[0.0; 4], &mut g, None).is_err());
    net.forward(&mut ws, &[0.0; 6]).unwrap();
    assert!(net.backward(&mut ws, &[0.0; 3], &mut g, None).is_err());
    assert!(net.backward(&mut ws, &[0.0; 4], &mut g[1..], None).is_err());
    net.backward(&mut ws, &[0.0; 4], &mut g, None).unwrap();
    assert!(Mlp::<f32>::zeros(&MlpConfig::new(3, &[0], 2, Activation::Elu)).is_err());
}

/// Multi-threaded forward/backward equals the single-threaded result closely (the GEMM
/// blocking differs), and the workspace grows for a larger batch.
#[test]
fn threads_agree_and_workspace_grows() {
    let cfg = MlpConfig::new(48, &[256, 128], 12, Activation::Elu);
    let net: Mlp = Mlp::new(&cfg, Init::default(), &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
    let b = 700;
    let x: Vec<f32> = (0..48 * b)
        .map(|i| ((i * 31 % 97) as f32 - 48.0) / 30.0)
        .collect();
    let go: Vec<f32> = (0..12 * b)
        .map(|i| ((i * 17 % 13) as f32 - 6.0) / 1000.0)
        .collect();
    let mut w1 = net.workspace(100);
    let mut w2 = net.workspace(b);
    w2.set_threads(2);
    let o1 = net.forward(&mut w1, &x).unwrap().to_vec();
    assert!(w1.capacity() >= b);
    let o2 = net.forward(&mut w2, &x).unwrap().to_vec();
    let o1d: Vec<f64> = o1.iter().map(|&v| v as f64).collect();
    let o2d: Vec<f64> = o2.iter().map(|&v| v as f64).collect();
    rel_close(&o2d, &o1d, 1e-5, "outputs");
    let mut g1 = vec![0.0; net.num_params()];
    let mut g2 = vec![0.0; net.num_params()];
    net.backward(&mut w1, &go, &mut g1, None).unwrap();
    net.backward(&mut w2, &go, &mut g2, None).unwrap();
    let g1d: Vec<f64> = g1.iter().map(|&v| v as f64).collect();
    let g2d: Vec<f64> = g2.iter().map(|&v| v as f64).collect();
    rel_close(&g2d, &g1d, 1e-4, "grads");
}

/// The one-sample forward pass into caller scratch gives the batched forward's outputs, for
/// every activation pair and several input scales; scratch narrower than the widest layer is
/// refused.
#[test]
fn forward_one_matches_the_batched_forward() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (act, out_act) in [
        (Activation::Elu, Activation::Identity),
        (Activation::Tanh, Activation::Tanh),
        (Activation::LeakyRelu, Activation::Identity),
    ] {
        let cfg = config(act, out_act);
        let net: Mlp<f32> = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
        let batch = 6;
        let x: Vec<f32> = random_vec(&mut rng, 5 * batch, 3.0)
            .into_iter()
            .map(|v| v as f32)
            .collect();
        let mut ws = net.workspace(batch);
        let y = net.forward(&mut ws, &x).unwrap().to_vec();
        let (mut a, mut b) = ([0.0f32; 7], [0.0f32; 7]);
        for s in 0..batch {
            let one = net
                .forward_one(&x[5 * s..5 * s + 5], &mut a, &mut b)
                .unwrap();
            for k in 0..3 {
                let (p, q) = (one[k], y[3 * s + k]);
                assert!(
                    (p - q).abs() <= 1e-5 * (1.0 + q.abs()),
                    "{act:?}: {p} vs {q}"
                );
            }
        }
        let mut narrow = [0.0f32; 6];
        assert!(net.forward_one(&x[..5], &mut narrow, &mut b).is_err());
        assert!(net.forward_one(&x[..4], &mut a, &mut b).is_err());
    }
}
