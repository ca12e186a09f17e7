//! `--sweep name=v1,v2,…`: one axis per flag; several flags span a grid (every combination).

use hsc_control::scenario::PARAM_NAMES;

/// One swept parameter with its values; `labels` keep the values as typed, for file names.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepAxis {
    /// The parameter, one of the scenario's `PARAM_NAMES` (checked by [`SweepAxis::parse`]).
    pub name: String,
    /// The values, in the order given (at least one).
    pub values: Vec<f64>,
    /// Each value as typed (`0.10` stays `0.10`), parallel to `values` and all distinct, so no
    /// two grid points share a file name.
    pub labels: Vec<String>,
}

/// One point of the grid: (parameter, value, value as typed) per axis, in flag order.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// (name, value, label) per axis.
    pub assignments: Vec<(String, f64, String)>,
}

impl SweepPoint {
    /// `eps=0.1_np=10`: the file-name suffix of this point.
    pub fn suffix(&self) -> String {
        self.assignments
            .iter()
            .map(|(name, _, label)| format!("{name}={label}"))
            .collect::<Vec<_>>()
            .join("_")
    }
}

impl SweepAxis {
    /// Parse `name=v1,v2,…`; the name must be one `Scenario::set_param` knows. A clap
    /// `value_parser` (`--sweep`), hence the `String` error clap shows as is.
    pub fn parse(text: &str) -> Result<SweepAxis, String> {
        let (name, list) = text
            .split_once('=')
            .ok_or_else(|| format!("expected NAME=V1,V2,…, got `{text}`"))?;
        let name = name.trim();
        if !PARAM_NAMES.contains(&name) {
            return Err(format!(
                "unknown parameter `{name}` (known: {})",
                PARAM_NAMES.join(", ")
            ));
        }
        let mut values = Vec::new();
        let mut labels = Vec::new();
        for raw in list.split(',') {
            let label = raw.trim();
            let value: f64 = label
                .parse()
                .map_err(|_| format!("`{name}`: `{label}` is not a number"))?;
            if !value.is_finite() {
                return Err(format!("`{name}`: `{label}` is not finite"));
            }
            if labels.iter().any(|l| l == label) {
                return Err(format!("`{name}`: `{label}` is listed twice"));
            }
            values.push(value);
            labels.push(label.to_string());
        }
        Ok(SweepAxis {
            name: name.to_string(),
            values,
            labels,
        })
    }
}

/// The same parameter given to two `--sweep`s.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("parameter `{0}` is swept twice")]
pub struct SweptTwice(pub String);

/// The grid of all combinations, first axis slowest; one empty point when there are no axes.
/// Errors when a parameter is swept twice.
pub fn grid(axes: &[SweepAxis]) -> Result<Vec<SweepPoint>, SweptTwice> {
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.name == a.name) {
            return Err(SweptTwice(a.name.clone()));
        }
    }
    let mut points = vec![SweepPoint {
        assignments: Vec::new(),
    }];
    for axis in axes {
        points = points
            .into_iter()
            .flat_map(|p| {
                axis.values
                    .iter()
                    .zip(&axis.labels)
                    .map(move |(v, l)| {
                        let mut q = p.clone();
                        q.assignments.push((axis.name.clone(), *v, l.clone()));
                        q
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(s: &str) -> SweepAxis {
        match SweepAxis::parse(s) {
            Ok(a) => a,
            Err(e) => panic!("{s}: {e}"),
        }
    }

    #[test]
    fn parses_values_and_keeps_labels() {
        let a = axis("eps=0, 0.05,0.10");
        assert_eq!(a.name, "eps");
        assert_eq!(a.values, vec![0.0, 0.05, 0.1]);
        assert_eq!(a.labels, vec!["0", "0.05", "0.10"]);
    }

    #[test]
    fn rejects_bad_axes() {
        assert!(SweepAxis::parse("eps").is_err());
        assert!(
            SweepAxis::parse("epz=1")
                .unwrap_err()
                .contains("unknown parameter")
        );
        assert!(
            SweepAxis::parse("eps=1,x")
                .unwrap_err()
                .contains("not a number")
        );
        assert!(SweepAxis::parse("eps=1,inf").is_err());
        assert!(SweepAxis::parse("eps=1,1").unwrap_err().contains("twice"));
    }

    #[test]
    fn grid_is_the_cartesian_product_first_axis_slowest() {
        let g = grid(&[axis("eps=0,0.1"), axis("np=10,20,30")]).unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(g[0].suffix(), "eps=0_np=10");
        assert_eq!(g[2].suffix(), "eps=0_np=30");
        assert_eq!(g[3].suffix(), "eps=0.1_np=10");
        assert_eq!(
            grid(&[]).unwrap(),
            vec![SweepPoint {
                assignments: vec![]
            }]
        );
        assert!(grid(&[axis("eps=0"), axis("eps=1")]).is_err());
    }
}
