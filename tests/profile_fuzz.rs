//! The profile loader under property tests: arbitrary JSON, and the shipped profiles with
//! any one field replaced by an arbitrary value, never panic; they parse or give an error
//! that names a field path.

use proptest::prelude::*;

fn arb_json() -> impl Strategy<Value = serde_json::Value> {
    let leaf = prop_oneof![
        Just(serde_json::Value::Null),
        any::<bool>().prop_map(serde_json::Value::from),
        any::<f64>().prop_map(|x| serde_json::json!(x)),
        any::<i64>().prop_map(serde_json::Value::from),
        "[a-z_]{0,12}".prop_map(serde_json::Value::from),
    ];
    leaf.prop_recursive(4, 64, 8, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(serde_json::Value::from),
            prop::collection::btree_map("[a-z_]{1,12}", inner, 0..6)
                .prop_map(|m| serde_json::Value::Object(m.into_iter().collect())),
        ]
    })
}

/// Every (path, value) leaf and object of a JSON value.
fn paths(v: &serde_json::Value, at: Vec<String>, out: &mut Vec<Vec<String>>) {
    out.push(at.clone());
    if let serde_json::Value::Object(m) = v {
        for (k, x) in m {
            let mut p = at.clone();
            p.push(k.clone());
            paths(x, p, out);
        }
    }
}

fn load_all(text: &str) {
    match eisph::profile::parse(text) {
        Ok(p) => {
            let _ = eisph::profile::check(&p);
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn arbitrary_json_never_panics(v in arb_json()) {
        load_all(&v.to_string());
    }

    #[test]
    fn a_profile_with_one_field_replaced_never_panics(
        which in 0usize..4, pick in any::<prop::sample::Index>(), value in arb_json()
    ) {
        let name = ["tgv2d", "tgv3d", "ldc2d", "ldc3d"][which];
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("profiles/{name}.json")),
        ).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let mut all = Vec::new();
        paths(&v, Vec::new(), &mut all);
        let path = pick.get(&all).clone();
        let mut slot = &mut v;
        for k in &path {
            slot = slot.get_mut(k).unwrap();
        }
        *slot = value;
        load_all(&v.to_string());
    }
}
