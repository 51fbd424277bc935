//! Tests of the sweep module as a whole, across its submodules.

use super::slurm::sh_quote;
use super::spec::{is_spec, parse_spec};

#[test]
fn specs_are_told_from_cases_and_quoting_is_safe() {
    assert!(is_spec("// a sweep\n\nSweep(base: \"x.ron\")"));
    // A byte-order mark first, as some editors write.
    assert!(is_spec("\u{feff}Sweep(base: \"x.ron\")"));
    assert!(parse_spec("\u{feff}Sweep(base: \"b.ron\")", "t").is_ok());
    assert!(!is_spec("Case(name: \"x\")"));
    assert_eq!(sh_quote("a b'c"), r"'a b'\''c'");
    assert_eq!(sh_quote("--dx"), "--dx");
    let s = parse_spec(
        "Sweep(base: \"b.ron\", vary: (dx_m: [1e-6, 5e-7], collision: [Bgk, Trt]))",
        "t",
    )
    .unwrap();
    assert_eq!(s.vary.dx_m.len(), 2);
    assert!(parse_spec("Sweep(base: \"b.ron\", vary: (dxm: [1e-6]))", "t").is_err());
}
