//! `--set KEY=VALUE`: a case key given on the command line over the file,
//! by its dotted path (`fluid.viscosity`, `material[0].modulus`), and
//! validated exactly as the file is.

use super::{Case, CaseError};

/// One override: the dotted key and its value as TOML (a bare word is a
/// string).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted path, e.g. `fluid.viscosity` or `material[0].modulus`.
    pub key: String,
    /// The value as written, e.g. `2e-3`, `"auto"`, `[0, 0, -9.81]`.
    pub value: String,
}

impl std::fmt::Display for Override {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.key, self.value)
    }
}

impl Override {
    /// Reads `KEY=VALUE`.
    pub fn parse(text: &str) -> Result<Override, CaseError> {
        let (key, value) = text.split_once('=').ok_or_else(|| {
            CaseError::new(
                format!("--set {text}"),
                "no `=` in the override",
                "write --set KEY=VALUE, e.g. --set fluid.viscosity=2e-3",
            )
        })?;
        let (key, value) = (key.trim(), value.trim());
        if key.is_empty() || value.is_empty() {
            return Err(CaseError::new(
                format!("--set {text}"),
                "the key or the value is empty",
                "write --set KEY=VALUE, e.g. --set run.end_time=0.5",
            ));
        }
        Ok(Override { key: key.to_string(), value: value.to_string() })
    }

    /// The value as TOML: a number, bool, string, array or inline table as
    /// TOML reads it, else the text as a string (so `drag=stokes` works).
    fn toml_value(&self) -> toml::Value {
        format!("v = {}", self.value)
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(self.value.clone()))
    }

    /// Sets the key in `table`, making the tables on its path that are not
    /// there (an `[output]` the file lacks); an indexed segment
    /// (`material[1]`) must name an entry the file has.
    fn apply(&self, table: &mut toml::Table) -> Result<(), CaseError> {
        let fail = |problem: String, fix: &str| CaseError::new(format!("--set {}", self.key), problem, fix);
        let segments: Vec<&str> = self.key.split('.').collect();
        let mut here = table;
        for (k, segment) in segments.iter().enumerate() {
            let (name, index) = match segment.split_once('[') {
                Some((name, rest)) => {
                    let index = rest.strip_suffix(']').and_then(|i| i.parse::<usize>().ok()).ok_or_else(|| {
                        fail(format!("`{segment}` is not NAME[INDEX]"), "write e.g. material[0].modulus")
                    })?;
                    (name, Some(index))
                }
                None => (*segment, None),
            };
            let last = k + 1 == segments.len();
            if last && index.is_none() {
                here.insert(name.to_string(), self.toml_value());
                return Ok(());
            }
            let entry = here.entry(name.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            let next = match (entry, index) {
                (toml::Value::Array(items), Some(i)) => {
                    let count = items.len();
                    items.get_mut(i).ok_or_else(|| {
                        fail(format!("the case has {count} [[{name}]] entries, not {}", i + 1), "index from 0")
                    })?
                }
                (_, Some(_)) => {
                    return Err(fail(format!("`{name}` is not a list of tables"), "drop the index"));
                }
                (value, None) => value,
            };
            if last {
                *next = self.toml_value();
                return Ok(());
            }
            here = next
                .as_table_mut()
                .ok_or_else(|| fail(format!("`{segment}` is a value, not a table"), "set the key itself"))?;
        }
        Ok(())
    }
}

impl Case {
    /// The case with `overrides` applied over its file, in order, and
    /// validated as a file is; an override that makes the case invalid is
    /// named in the error. The case's `source` becomes the text of the
    /// result (what ran), and `overrides` lists them.
    pub fn with_overrides(&self, overrides: &[Override]) -> Result<Case, CaseError> {
        if overrides.is_empty() {
            return Ok(self.clone());
        }
        let mut table: toml::Table = self
            .source
            .parse()
            .map_err(|e| CaseError::new("case", format!("the case is not a TOML table: {e}"), "fix the case file"))?;
        for o in overrides {
            o.apply(&mut table)?;
        }
        let keys: Vec<&str> = overrides.iter().map(|o| o.key.as_str()).collect();
        let text = toml::to_string(&table).map_err(|e| {
            CaseError::new(
                format!("--set {}", keys.join(", ")),
                format!("cannot write the case: {e}"),
                "give TOML values",
            )
        })?;
        let case = Case::parse(&text, &self.name).map_err(|e| {
            // The override the error is about: the one whose key it names
            // (or whose line it quotes), else all of them.
            let last_segment = |key: &str| key.rsplit(['.', ']']).next().unwrap_or(key).to_string();
            let named = overrides.iter().rev().find(|o| {
                e.key.starts_with(&o.key) || o.key.starts_with(&e.key) || {
                    let word = last_segment(&o.key);
                    e.problem.contains(&format!("`{word}`")) || e.problem.contains(&format!("{word} ="))
                }
            });
            let key = named.map_or(keys.join(", "), |o| o.key.clone());
            let problem = e.problem.lines().last().unwrap_or(&e.problem).trim().to_string();
            CaseError::new(format!("--set {key}"), format!("{problem} (at `{}`)", e.key), e.fix)
        })?;
        Ok(Case { overrides: overrides.iter().map(Override::to_string).collect(), ..case })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CASE: &str = "[domain]\nmin = [0, 0, 0]\nmax = [1e-3, 1e-3, 1e-3]\n[fluid]\nviscosity = 1e-3\n\
        [[material]]\nname = \"glass\"\ndensity = 2500\nmodulus = 1e11\n[[particles]]\nlayout = \"column\"\n\
        material = \"glass\"\ndiameter = 1e-4\nbase = [5e-4, 5e-4, 1e-4]\nspacing = 2e-4\ncount = 2\n\
        [run]\nend_time = 0.01\noutput_interval = 0.001\n";

    fn set(items: &[&str]) -> Result<Case, CaseError> {
        let overrides: Vec<Override> = items.iter().map(|t| Override::parse(t).expect("KEY=VALUE")).collect();
        Case::parse(CASE, "t").expect("valid").with_overrides(&overrides)
    }

    #[test]
    fn overrides_set_values_tables_and_indexed_entries() {
        let case =
            set(&["fluid.viscosity=2e-3", "material[0].modulus=1e9", "output.fields=false", "run.time_step=auto"])
                .expect("valid overrides");
        assert_eq!(case.file.fluid.viscosity, 2e-3);
        assert_eq!(case.file.material[0].modulus, 1e9);
        assert_eq!(
            case.overrides,
            ["fluid.viscosity=2e-3", "material[0].modulus=1e9", "output.fields=false", "run.time_step=auto"]
        );
        assert!(Case::parse(&case.source, "t").is_ok(), "the source is the case that ran");
    }

    #[test]
    fn bad_overrides_are_refused_naming_the_key() {
        for (items, key, words) in [
            (&["fluid.viscosty=2e-3"][..], "--set fluid.viscosty", "unknown field"),
            (&["fluid.viscosity=-1"][..], "--set fluid.viscosity", ">= 0"),
            (&["material[3].modulus=1e9"][..], "--set material[3].modulus", "1 [[material]] entries"),
            (&["run.end_time=soon"][..], "--set run.end_time", "invalid type"),
            (&["fluid.viscosity.x=1"][..], "--set fluid.viscosity.x", "is a value"),
        ] {
            let err = set(items).expect_err("refused");
            assert_eq!(err.key, key, "{err}");
            assert!(err.to_string().contains(words), "{err}");
        }
        assert!(Override::parse("fluid.viscosity").is_err());
    }
}
