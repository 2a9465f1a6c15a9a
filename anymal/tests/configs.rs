//! Every configuration file shipped in `anymal/configs/` parses and validates.

use anymal::config::Config;

#[test]
fn shipped_configs_are_valid() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/configs");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let c = Config::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                c != Config::default(),
                "{} changes something",
                path.display()
            );
            n += 1;
        }
    }
    assert!(n >= 1);
    let hs = Config::from_file(format!("{dir}/high_speed.toml").as_ref()).unwrap();
    assert_eq!(hs.commands.vx[1], 1.6);
}
