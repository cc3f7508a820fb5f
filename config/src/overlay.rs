//! Overlaying a user's TOML document on the embedded default.

use toml::Table;

/// Merges `user` into `base`: tables merge key by key, recursively; any other value (numbers,
/// strings, arrays) in `user` replaces the one in `base` whole.
pub(crate) fn overlay(base: &mut Table, user: Table) {
    for (key, value) in user {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(u)) => overlay(b, u),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_merge_and_scalars_replace() {
        let mut base: Table = toml::from_str("a = 1\n[t]\nx = 1\ny = [1, 2]\n").unwrap();
        let user: Table = toml::from_str("[t]\ny = [3]\nz = 4\n").unwrap();
        overlay(&mut base, user);
        assert_eq!(base["a"].as_integer(), Some(1));
        assert_eq!(base["t"]["x"].as_integer(), Some(1));
        assert_eq!(base["t"]["y"].as_array().map(|a| a.len()), Some(1));
        assert_eq!(base["t"]["z"].as_integer(), Some(4));
    }
}
