//! `KEY=VALUE` changes to a TOML document from outside its file: `walk --set`,
//! `sweep --set` and a sweep's varied keys. A key is a dotted path into the
//! document (`plant.l`, `cost.w_terrain`, `pushes[0].impulse`); a missing table
//! is created, a list entry must exist.

use toml::{Table, Value};

/// `KEY=VALUE`, the value read as TOML (`0.01`, `true`, `"paper_eq14"`, `[1, 2]`), else
/// as a string.
pub fn parse(arg: &str) -> Result<(String, Value), String> {
    let (k, v) = arg
        .split_once('=')
        .ok_or_else(|| format!("--set {arg}: expected KEY=VALUE"))?;
    let k = k.trim();
    if k.is_empty() {
        return Err(format!("--set {arg}: empty KEY"));
    }
    let value = match toml::from_str::<Table>(&format!("v = {v}")) {
        Ok(mut t) if t.len() == 1 => t.remove("v"),
        // `seed=1<newline>foo=2`: more than one value, which would be lost.
        Ok(t) => {
            let extra: Vec<&str> = t.keys().filter(|x| *x != "v").map(String::as_str).collect();
            return Err(format!(
                "--set {k}: the value holds more than one TOML value (also {}); give one KEY=VALUE per --set",
                extra.join(", ")
            ));
        }
        Err(_) => None,
    };
    let value = match value {
        Some(value) => value,
        None => {
            let text = v.trim();
            // A whole number TOML cannot hold (its integers are 64-bit signed):
            // said, not passed on as a string.
            let digits = text.strip_prefix(['+', '-']).unwrap_or(text);
            let whole = !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit());
            if whole && text.parse::<i64>().is_err() {
                return Err(format!(
                    "--set {k}={text}: integers must lie in {}..={} (TOML's 64-bit signed range)",
                    i64::MIN,
                    i64::MAX
                ));
            }
            Value::String(text.to_string())
        }
    };
    Ok((k.to_string(), value))
}

/// `text` (a TOML document) with every `(key, value)` of `set` applied in order,
/// written out again. The error names the key.
pub fn apply(text: &str, set: &[(String, Value)]) -> Result<String, String> {
    let mut table: Table = toml::from_str(text).map_err(|e| e.message().trim().to_string())?;
    for (k, v) in set {
        set_path(&mut table, k, v.clone()).map_err(|m| format!("--set {k}: {m}"))?;
    }
    toml::to_string(&table).map_err(|e| e.to_string())
}

/// One segment of a dotted path: a key and an optional array index.
pub fn segments(path: &str) -> Result<Vec<(String, Option<usize>)>, String> {
    path.split('.')
        .map(|seg| match seg.split_once('[') {
            Some((k, rest)) => {
                let i = rest
                    .strip_suffix(']')
                    .and_then(|i| i.parse::<usize>().ok())
                    .ok_or_else(|| format!("bad index in `{seg}`"))?;
                Ok((k.to_string(), Some(i)))
            }
            None if seg.is_empty() => Err("empty key segment".to_string()),
            None => Ok((seg.to_string(), None)),
        })
        .collect()
}

/// Set dotted `path` to `value` in `table`, creating missing tables.
pub fn set_path(table: &mut Table, path: &str, value: Value) -> Result<(), String> {
    let segs = segments(path)?;
    let mut cur = table;
    for (n, (key, index)) in segs.iter().enumerate() {
        let last = n + 1 == segs.len();
        match index {
            None if last => {
                cur.insert(key.clone(), value);
                return Ok(());
            }
            None => {
                let entry = cur
                    .entry(key.clone())
                    .or_insert_with(|| Value::Table(Table::new()));
                cur = entry
                    .as_table_mut()
                    .ok_or_else(|| format!("`{key}` is not a table"))?;
            }
            Some(i) => {
                let arr = cur
                    .get_mut(key)
                    .and_then(Value::as_array_mut)
                    .ok_or_else(|| format!("the scenario has no `{key}` list"))?;
                let len = arr.len();
                let item = arr
                    .get_mut(*i)
                    .ok_or_else(|| format!("`{key}` has {len} entries, no [{i}]"))?;
                if last {
                    *item = value;
                    return Ok(());
                }
                cur = item
                    .as_table_mut()
                    .ok_or_else(|| format!("`{key}[{i}]` is not a table"))?;
            }
        }
    }
    Ok(())
}

/// Dotted keys written unquoted (`plant.l = …`) parse as nested tables:
/// flatten them back to `("plant.l", …)`, in order.
pub fn flatten(table: &Table) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    for (k, v) in table {
        match v {
            Value::Table(t) => out.extend(
                flatten(t)
                    .into_iter()
                    .map(|(k2, v2)| (format!("{k}.{k2}"), v2)),
            ),
            other => out.push((k.clone(), other.clone())),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "seed = 7\n[walk]\nsteps = 30\n[[pushes]]\nstep = 6\nimpulse = 2.0\n";

    #[test]
    fn a_value_set_by_its_dotted_path_is_read_back_and_the_rest_is_kept() {
        let set = [
            parse("walk.steps=5").unwrap(),
            parse("pushes[0].impulse=-3.5").unwrap(),
            parse("plant.l=0.95").unwrap(),
        ];
        let t: Table = toml::from_str(&apply(DOC, &set).unwrap()).unwrap();
        assert_eq!(t["walk"]["steps"].as_integer(), Some(5));
        assert_eq!(t["pushes"][0]["impulse"].as_float(), Some(-3.5));
        assert_eq!(t["pushes"][0]["step"].as_integer(), Some(6));
        assert_eq!(t["plant"]["l"].as_float(), Some(0.95));
        assert_eq!(t["seed"].as_integer(), Some(7));
    }

    #[test]
    fn a_value_that_is_not_toml_is_a_string_and_a_list_stays_a_list() {
        assert_eq!(
            parse("k=paper_eq14").unwrap().1.as_str(),
            Some("paper_eq14")
        );
        let (_, v) = parse("noise.std=[0.1, 0.2]").unwrap();
        assert_eq!(v.as_array().map(Vec::len), Some(2));
    }

    #[test]
    fn a_value_that_would_be_lost_or_changed_is_an_error_naming_the_key() {
        let e = parse("seed=18446744073709551615").unwrap_err();
        assert!(
            e.contains("seed=18446744073709551615") && e.contains("9223372036854775807"),
            "{e}"
        );
        let e = parse("seed=1\nfoo=2").unwrap_err();
        assert!(e.contains("seed") && e.contains("foo"), "{e}");
        assert_eq!(
            parse("seed=9223372036854775807").unwrap().1.as_integer(),
            Some(i64::MAX)
        );
        assert_eq!(parse("name=run_2").unwrap().1.as_str(), Some("run_2"));
    }

    #[test]
    fn a_path_the_document_cannot_take_is_an_error_naming_the_key() {
        let bad = |arg: &str| apply(DOC, &[parse(arg).unwrap()]).unwrap_err();
        assert!(bad("pushes[1].step=2").contains("pushes[1].step"));
        assert!(bad("seed.x=1").contains("`seed` is not a table"));
        assert!(bad("walk..steps=1").contains("empty key segment"));
        assert!(parse("steps").unwrap_err().contains("expected KEY=VALUE"));
        assert!(parse("=3").unwrap_err().contains("empty KEY"));
    }
}
