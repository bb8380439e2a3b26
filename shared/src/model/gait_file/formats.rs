//! The readers of each gait-file format: OpenSim `.mot` / `.sto`, CSV, C3D (MODEL.md [I-17]).

use super::*;

/// The index of the column `wanted` (setting `key`): exact, else the only
/// case-insensitive match.
fn find_column(names: &[String], wanted: &str, key: &str) -> Result<usize, GaitFileError> {
    let wanted = wanted.trim();
    if let Some(i) = names.iter().position(|n| n == wanted) {
        return Ok(i);
    }
    let matches: Vec<usize> = (0..names.len()).filter(|&i| names[i].eq_ignore_ascii_case(wanted)).collect();
    match matches.as_slice() {
        [i] => Ok(*i),
        [] => {
            Err(GaitFileError::MissingColumn { key: key.to_owned(), column: wanted.to_owned(), found: names.to_vec() })
        }
        _ => Err(GaitFileError::Ambiguous {
            key: key.to_owned(),
            name: wanted.to_owned(),
            matches: matches.iter().map(|&i| names[i].clone()).collect(),
        }),
    }
}

/// The index of the time column: the first of `candidates` present (any case).
fn find_time(names: &[String], candidates: &[&str]) -> Result<usize, GaitFileError> {
    candidates.iter().find_map(|c| names.iter().position(|n| n.eq_ignore_ascii_case(c))).ok_or_else(|| {
        GaitFileError::MissingTime {
            expected: candidates.iter().map(|c| format!("{c:?}")).collect::<Vec<_>>().join(" or "),
            found: names.to_vec(),
        }
    })
}

/// The unit for a text format: `in_degrees` if set, else the header's (if any), else
/// an error with `why`.
fn text_unit(p: &GaitFileParams, header: Option<bool>, why: &str) -> Result<bool, GaitFileError> {
    match (p.in_degrees, header) {
        (InDegrees::Set(d), _) => Ok(d),
        (InDegrees::Auto, Some(d)) => Ok(d),
        (InDegrees::Auto, None) => Err(GaitFileError::UnknownUnit { reason: why.to_owned() }),
    }
}

/// Column names and data rows (line number from 1, fields) of a text table.
struct Table<'a> {
    names: Vec<String>,
    rows: Vec<(usize, Vec<&'a str>)>,
}

impl Table<'_> {
    /// The time and both columns, checked (field counts, numbers, finite, increasing).
    fn extract(&self, time_names: &[&str], p: &GaitFileParams, in_degrees: bool) -> Result<Raw, GaitFileError> {
        let it = find_time(&self.names, time_names)?;
        let ic = [
            find_column(&self.names, &p.hip_column, "hip_column")?,
            find_column(&self.names, &p.knee_column, "knee_column")?,
        ];
        let mut time_s = Vec::with_capacity(self.rows.len());
        let mut value = [Vec::with_capacity(self.rows.len()), Vec::with_capacity(self.rows.len())];
        for (line, fields) in &self.rows {
            if fields.len() != self.names.len() {
                return Err(GaitFileError::Row {
                    line: *line,
                    reason: format!("{} values, but the header names {} columns", fields.len(), self.names.len()),
                });
            }
            let number = |i: usize| -> Result<f64, GaitFileError> {
                let v: f64 = fields[i].parse().map_err(|_| GaitFileError::Row {
                    line: *line,
                    reason: format!("column {:?}: {:?} is not a number", self.names[i], fields[i]),
                })?;
                if !v.is_finite() {
                    return Err(GaitFileError::NonFinite {
                        column: self.names[i].clone(),
                        at: format!("line {line}"),
                        value: fields[i].to_owned(),
                    });
                }
                Ok(v)
            };
            time_s.push(number(it)?);
            value[0].push(number(ic[0])?);
            value[1].push(number(ic[1])?);
        }
        check_increasing(&time_s, |k| format!("line {}", self.rows[k].0))?;
        Ok(Raw { time_s, value, columns: [self.names[ic[0]].clone(), self.names[ic[1]].clone()], in_degrees })
    }
}

/// OpenSim `.mot` / `.sto`: header up to `endheader`, column names, whitespace rows.
pub(super) fn read_opensim(text: &str, p: &GaitFileParams) -> Result<Raw, GaitFileError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
    let mut header_degrees = None;
    let mut ended = false;
    for (line, l) in lines.by_ref() {
        if l.eq_ignore_ascii_case("endheader") {
            ended = true;
            break;
        }
        if let Some((key, value)) = l.split_once('=')
            && key.trim().eq_ignore_ascii_case("inDegrees")
        {
            header_degrees = Some(match value.trim().to_ascii_lowercase().as_str() {
                "yes" | "true" => true,
                "no" | "false" => false,
                other => {
                    return Err(GaitFileError::Header {
                        reason: format!("line {line}: inDegrees={other:?}, expected yes or no"),
                    });
                }
            });
        }
    }
    if !ended {
        return Err(GaitFileError::Header {
            reason: "no line `endheader`: an OpenSim .mot / .sto file has a header ending with a line `endheader`, \
                     then a row of column names and the data rows"
                .to_owned(),
        });
    }
    let mut lines = lines.filter(|(_, l)| !l.is_empty());
    let Some((_, names)) = lines.next() else {
        return Err(GaitFileError::Header { reason: "no row of column names after `endheader`".to_owned() });
    };
    let names: Vec<String> = if names.contains('\t') {
        names.split('\t').map(str::trim).filter(|n| !n.is_empty()).map(str::to_owned).collect()
    } else {
        names.split_whitespace().map(str::to_owned).collect()
    };
    let rows = lines.map(|(line, l)| (line, l.split_whitespace().collect())).collect();
    let in_degrees = text_unit(
        p,
        header_degrees,
        "in_degrees = \"auto\", but the file's header has no inDegrees=yes|no line to tell degrees from radians",
    )?;
    Table { names, rows }.extract(&["time"], p, in_degrees)
}

/// CSV: `#` comments and blank lines skipped, one header row, comma-separated values.
pub(super) fn read_csv(text: &str, p: &GaitFileParams) -> Result<Raw, GaitFileError> {
    let in_degrees = text_unit(
        p,
        None,
        "a CSV file does not say whether its angles are degrees or radians (in_degrees = \"auto\")",
    )?;
    let mut lines =
        text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err(GaitFileError::Header { reason: "the CSV file has no header row (column names)".to_owned() });
    };
    let names: Vec<String> = split_csv(header).into_iter().map(str::to_owned).collect();
    let rows = lines.map(|(line, l)| (line, split_csv(l))).collect();
    Table { names, rows }.extract(&CSV_TIME_COLUMNS, p, in_degrees)
}

/// The fields of a CSV line, trimmed of spaces and surrounding quotes.
fn split_csv(line: &str) -> Vec<&str> {
    line.split(',').map(|f| f.trim().trim_matches('"').trim()).collect()
}

/// A C3D label without padding.
fn clean_label(label: &str) -> String {
    label.trim_matches(|c: char| c.is_whitespace() || c == '\0').to_owned()
}

/// The index of the point `wanted` among `labels`: exact, else `<prefix>:wanted`, each
/// first as spelt then in any case; more than one prefixed match is ambiguous.
fn find_point(labels: &[String], wanted: &str, key: &str) -> Result<usize, GaitFileError> {
    let wanted = wanted.trim();
    let suffix = |l: &String, ci: bool| {
        l.rsplit_once(':').is_some_and(|(_, name)| if ci { name.eq_ignore_ascii_case(wanted) } else { name == wanted })
    };
    type Rule<'r> = &'r dyn Fn(&String) -> bool;
    let rules: [Rule; 4] =
        [&|l| l == wanted, &|l| l.eq_ignore_ascii_case(wanted), &|l| suffix(l, false), &|l| suffix(l, true)];
    for rule in rules {
        let matches: Vec<usize> = (0..labels.len()).filter(|&i| rule(&labels[i])).collect();
        match matches.as_slice() {
            [] => {}
            [i] => return Ok(*i),
            _ => {
                return Err(GaitFileError::Ambiguous {
                    key: key.to_owned(),
                    name: wanted.to_owned(),
                    matches: matches.iter().map(|&i| labels[i].clone()).collect(),
                });
            }
        }
    }
    Err(GaitFileError::MissingPoint { key: key.to_owned(), point: wanted.to_owned(), found: labels.to_vec() })
}

/// C3D through `c3dio`: two points' components, time from the point rate.
pub(super) fn read_c3d(bytes: &[u8], p: &GaitFileParams) -> Result<Raw, GaitFileError> {
    // The C3D header: parameter block number (≥ 2) and the key byte 0x50.
    if bytes.len() < 512 || bytes[0] < 2 || bytes[1] != 0x50 {
        return Err(GaitFileError::C3d {
            reason: "no C3D header (the first two bytes are not a parameter block number and 0x50)".to_owned(),
        });
    }
    // c3dio indexes the file's blocks as its header says; a damaged file must be an error,
    // not a panic of the caller.
    let c3d = std::panic::catch_unwind(|| c3dio::C3d::from_bytes(bytes).map_err(|e| format!("{e:?}")))
        .map_err(|_| GaitFileError::C3d { reason: "the reader failed on a damaged file".to_owned() })?
        .map_err(|reason| GaitFileError::C3d { reason })?;
    let points = &c3d.points;
    let mut labels: Vec<String> = points.labels.iter().map(|l| clean_label(l)).collect();
    // More than 255 points continue in POINT:LABELS2, LABELS3, …
    for k in 2.. {
        let Some(more) = c3d.parameters.get("POINT", &format!("LABELS{k}")) else { break };
        let more: Vec<String> = more.try_into().unwrap_or_default();
        labels.extend(more.iter().map(|l| clean_label(l)));
    }
    labels.truncate(points.cols());
    let ip = [find_point(&labels, &p.hip_column, "hip_column")?, find_point(&labels, &p.knee_column, "knee_column")?];
    let comp = [p.hip_component as usize, p.knee_component as usize];
    let rate_hz = f64::from(points.frame_rate);
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(GaitFileError::C3d { reason: format!("the point frame rate {rate_hz} Hz is not positive") });
    }
    let angle_units: Option<String> = c3d.parameters.get("POINT", "ANGLE_UNITS").and_then(|u| u.try_into().ok());
    let in_degrees = match p.in_degrees {
        InDegrees::Set(d) => d,
        InDegrees::Auto => !angle_units.is_some_and(|u| u.trim().to_ascii_lowercase().starts_with("rad")),
    };
    let columns = [0, 1].map(|j| format!("{}[{}]", labels[ip[j]], comp[j]));
    let frames = points.rows();
    let first_frame = usize::from(points.first_frame);
    let time_s: Vec<f64> = (0..frames).map(|k| k as f64 / rate_hz).collect();
    let mut value = [Vec::with_capacity(frames), Vec::with_capacity(frames)];
    for k in 0..frames {
        for j in 0..2 {
            let at = || format!("frame {} (t = {:.4} s)", first_frame + k, time_s[k]);
            let point =
                points.get(k, ip[j]).ok_or_else(|| GaitFileError::C3d { reason: format!("no data at {}", at()) })?;
            let v = f64::from(point.point[comp[j]]);
            if point.residual < 0.0 {
                return Err(GaitFileError::NonFinite {
                    column: columns[j].clone(),
                    at: at(),
                    value: format!("an invalid point, residual {}", point.residual),
                });
            }
            if !v.is_finite() {
                return Err(GaitFileError::NonFinite { column: columns[j].clone(), at: at(), value: v.to_string() });
            }
            value[j].push(v);
        }
    }
    Ok(Raw { time_s, value, columns, in_degrees })
}
