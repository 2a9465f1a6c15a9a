//! Writes the critic of a training checkpoint as an MLP file (`Mlp::save`), to ship it beside
//! the policy exported from the same run (a run that starts from the policy then starts its
//! critic from it: `Runner::warm_start_critic`).
//!
//! `cargo run --release -p rl --example checkpoint_critic -- CHECKPOINT OUT.safetensors`

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [checkpoint, out] = args.as_slice() else {
        return Err("usage: checkpoint_critic CHECKPOINT OUT.safetensors".into());
    };
    let critic = rl::checkpoint::critic(std::path::Path::new(checkpoint))?;
    critic.save(std::path::Path::new(out))?;
    println!(
        "{out}: critic of {checkpoint}, layers {:?}",
        critic.config().sizes()
    );
    Ok(())
}
