//! The ASF parser: units, root, bone data and hierarchy, in file axes and units.

use crate::mocap::axes::axis_unit;
use crate::mocap::error::Source;
use crate::mocap::{MocapError, ParseError};
use glam::{Quat, Vec3};
use std::collections::HashMap;

/// One degree of freedom of a bone or of the root.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Dof {
    /// Rotation about axis 0, 1, 2 (x, y, z).
    Rot(usize),
    /// Translation along axis 0, 1, 2.
    Trans(usize),
    /// Bone length change.
    Length,
}

impl Dof {
    fn parse(t: &str) -> Option<Dof> {
        match t.to_ascii_lowercase().as_str() {
            "rx" => Some(Dof::Rot(0)),
            "ry" => Some(Dof::Rot(1)),
            "rz" => Some(Dof::Rot(2)),
            "tx" => Some(Dof::Trans(0)),
            "ty" => Some(Dof::Trans(1)),
            "tz" => Some(Dof::Trans(2)),
            "l" => Some(Dof::Length),
            _ => None,
        }
    }
}

/// A bone in file axes and units; bone 0 is the root.
#[derive(Clone, Debug)]
pub(super) struct Bone {
    pub name: String,
    /// Where the bone was defined (for errors).
    pub line: usize,
    /// Unit direction, world axes, rest pose.
    pub direction: Vec3,
    pub length: f32,
    /// `C`: the bone's own frame in the world.
    pub c: Quat,
    pub dofs: Vec<Dof>,
}

#[derive(Clone, Debug)]
pub(super) struct Root {
    pub position: Vec3,
}

#[derive(Clone, Debug)]
pub(super) struct Asf {
    /// `:units length`.
    pub length_unit: f64,
    /// `:units angle` is degrees.
    pub degrees: bool,
    pub root: Root,
    pub bones: Vec<Bone>,
    pub parent: Vec<Option<usize>>,
    pub children: Vec<Vec<usize>>,
    pub index: HashMap<String, usize>,
}

/// `R_third · R_second · R_first` of angles about x, y, z (radians) in the order of
/// `order` (axis indices): the first letter applies first.
pub(super) fn ordered_rotation(angles: [f32; 3], order: [usize; 3]) -> Quat {
    order.iter().fold(Quat::IDENTITY, |acc, &a| Quat::from_axis_angle(axis_unit(a), angles[a]) * acc)
}

fn parse_order(src: &Source, line: usize, t: &str) -> Result<[usize; 3], MocapError> {
    let mut order = [0usize; 3];
    let letters: Vec<char> = t.to_ascii_uppercase().chars().collect();
    let ok = letters.len() == 3
        && letters.iter().enumerate().all(|(k, &c)| {
            let a = match c {
                'X' => 0,
                'Y' => 1,
                'Z' => 2,
                _ => return false,
            };
            order[k] = a;
            true
        })
        && order[0] != order[1]
        && order[1] != order[2]
        && order[0] != order[2];
    if ok {
        Ok(order)
    } else {
        Err(src.expected(line, "an axis order such as XYZ", &format!("'{t}'")))
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Section {
    Preamble,
    Units,
    Documentation,
    Root,
    Bonedata,
    Hierarchy,
    Other,
}

/// A bone being read between `begin` and `end`.
#[derive(Default)]
struct Draft {
    line: usize,
    name: Option<String>,
    direction: Option<Vec3>,
    length: Option<f32>,
    axis: Option<([f32; 3], [usize; 3], usize)>,
    dofs: Vec<Dof>,
}

struct Parser<'s> {
    src: &'s Source,
    length_unit: f64,
    degrees: bool,
    root_order: Option<Vec<Dof>>,
    root_axis: [usize; 3],
    root_position: Vec3,
    root_orientation: [f32; 3],
    seen_root: bool,
    seen_bonedata: bool,
    seen_hierarchy: bool,
    bones: Vec<Bone>,
    draft: Option<Draft>,
    /// Raw angles of the bones' axis (converted once the angle unit is surely known).
    hierarchy: Vec<(usize, Vec<String>)>,
    in_hierarchy_block: bool,
}

fn numbers<const N: usize>(src: &Source, line: usize, toks: &[&str], what: &str) -> Result<[f32; N], MocapError> {
    if toks.len() < N {
        return Err(src.err(line, ParseError::ValueCount { what: what.to_string(), expected: N, found: toks.len() }));
    }
    let mut out = [0f32; N];
    for (k, t) in toks.iter().take(N).enumerate() {
        out[k] = src.number(line, t)? as f32;
    }
    Ok(out)
}

fn exactly(src: &Source, line: usize, toks: &[&str], n: usize, what: &str) -> Result<(), MocapError> {
    if toks.len() != n {
        return Err(src.err(line, ParseError::ValueCount { what: what.to_string(), expected: n, found: toks.len() }));
    }
    Ok(())
}

impl<'s> Parser<'s> {
    fn units(&mut self, line: usize, key: &str, rest: &[&str]) -> Result<(), MocapError> {
        match key {
            "mass" => {
                exactly(self.src, line, rest, 1, "mass")?;
                self.src.number(line, rest[0])?;
            }
            "length" => {
                exactly(self.src, line, rest, 1, "length")?;
                let v = self.src.number(line, rest[0])?;
                if v <= 0.0 {
                    return Err(self.src.invalid(line, "length unit must be positive"));
                }
                self.length_unit = v;
            }
            "angle" => {
                exactly(self.src, line, rest, 1, "angle")?;
                self.degrees = match rest[0].to_ascii_lowercase().as_str() {
                    "deg" | "degree" | "degrees" => true,
                    "rad" | "radian" | "radians" => false,
                    other => return Err(self.src.expected(line, "deg or rad", &format!("'{other}'"))),
                };
            }
            other => return Err(self.src.expected(line, "mass, length or angle", &format!("'{other}'"))),
        }
        Ok(())
    }

    fn root(&mut self, line: usize, key: &str, rest: &[&str]) -> Result<(), MocapError> {
        match key {
            "order" => {
                let mut order = Vec::with_capacity(rest.len());
                for t in rest {
                    match Dof::parse(t) {
                        Some(d @ (Dof::Rot(_) | Dof::Trans(_))) => order.push(d),
                        _ => return Err(self.src.expected(line, "TX TY TZ RX RY RZ in some order", &format!("'{t}'"))),
                    }
                }
                self.root_order = Some(order);
            }
            "axis" => {
                exactly(self.src, line, rest, 1, "root axis")?;
                self.root_axis = parse_order(self.src, line, rest[0])?;
            }
            "position" => {
                exactly(self.src, line, rest, 3, "root position")?;
                self.root_position = Vec3::from_array(numbers::<3>(self.src, line, rest, "root position")?);
            }
            "orientation" => {
                exactly(self.src, line, rest, 3, "root orientation")?;
                self.root_orientation = numbers::<3>(self.src, line, rest, "root orientation")?;
            }
            other => {
                return Err(self.src.expected(line, "order, axis, position or orientation", &format!("'{other}'")))
            }
        }
        Ok(())
    }

    fn bone_line(&mut self, line: usize, key: &str, rest: &[&str], tokens: &[&str]) -> Result<(), MocapError> {
        let src = self.src;
        let Some(draft) = self.draft.as_mut() else {
            return match key {
                "begin" => {
                    self.draft = Some(Draft { line, ..Draft::default() });
                    Ok(())
                }
                _ => Err(src.expected(line, "'begin' of a bone", &format!("'{}'", tokens[0]))),
            };
        };
        match key {
            "id" | "bodymass" | "cofmass" | "limits" => {}
            _ if key.starts_with('(') => {} // continuation of limits
            "name" => {
                exactly(src, line, rest, 1, "name")?;
                draft.name = Some(rest[0].to_string());
            }
            "direction" => {
                exactly(src, line, rest, 3, "direction")?;
                draft.direction = Some(Vec3::from_array(numbers::<3>(src, line, rest, "direction")?));
            }
            "length" => {
                exactly(src, line, rest, 1, "length")?;
                let l = src.number(line, rest[0])?;
                if l < 0.0 {
                    return Err(src.invalid(line, "bone length must not be negative"));
                }
                draft.length = Some(l as f32);
            }
            "axis" => {
                exactly(src, line, rest, 4, "axis (3 angles and an order)")?;
                let angles = numbers::<3>(src, line, rest, "axis")?;
                let order = parse_order(src, line, rest[3])?;
                draft.axis = Some((angles, order, line));
            }
            "dof" => {
                draft.dofs.clear();
                for t in rest {
                    let d = Dof::parse(t)
                        .ok_or_else(|| src.expected(line, "rx, ry, rz, tx, ty, tz or l", &format!("'{t}'")))?;
                    draft.dofs.push(d);
                }
            }
            "end" => {
                let Some(draft) = self.draft.take() else {
                    return Ok(());
                };
                self.finish_bone(draft, line)?;
            }
            _ => {
                return Err(src.expected(
                    line,
                    "a bone field (id, name, direction, length, axis, dof, limits) or 'end'",
                    &format!("'{}'", tokens[0]),
                ))
            }
        }
        Ok(())
    }

    fn finish_bone(&mut self, d: Draft, end_line: usize) -> Result<(), MocapError> {
        let src = self.src;
        let missing = |what: &str| {
            src.err(
                end_line,
                ParseError::MissingSection { section: format!("'{what}' in the bone begun at line {}", d.line) },
            )
        };
        let name = d.name.clone().ok_or_else(|| missing("name"))?;
        let direction = d.direction.ok_or_else(|| missing("direction"))?;
        let length = d.length.ok_or_else(|| missing("length"))?;
        let direction = direction.try_normalize().unwrap_or(Vec3::ZERO);
        if name.eq_ignore_ascii_case("root") || self.bones.iter().any(|b| b.name == name) {
            return Err(src.invalid(d.line, format!("bone '{name}' is defined twice")));
        }
        let to_rad = |v: f32| if self.degrees { v.to_radians() } else { v };
        let c = match d.axis {
            Some((a, order, _)) => ordered_rotation([to_rad(a[0]), to_rad(a[1]), to_rad(a[2])], order),
            None => Quat::IDENTITY,
        };
        self.bones.push(Bone { name, line: d.line, direction, length, c, dofs: d.dofs });
        Ok(())
    }

    fn hierarchy_line(&mut self, line: usize, tokens: &[&str]) -> Result<(), MocapError> {
        match tokens[0].to_ascii_lowercase().as_str() {
            "begin" => self.in_hierarchy_block = true,
            "end" => self.in_hierarchy_block = false,
            _ => {
                if !self.in_hierarchy_block {
                    return Err(self.src.expected(line, "'begin'", &format!("'{}'", tokens[0])));
                }
                let names = tokens.iter().map(|t| t.to_string()).collect();
                self.hierarchy.push((line, names));
            }
        }
        Ok(())
    }
}

/// Parses ASF text.
pub(super) fn parse(text: &str, src: &Source) -> Result<Asf, MocapError> {
    let mut p = Parser {
        src,
        length_unit: 1.0,
        degrees: true,
        root_order: None,
        root_axis: [0, 1, 2],
        root_position: Vec3::ZERO,
        root_orientation: [0.0; 3],
        seen_root: false,
        seen_bonedata: false,
        seen_hierarchy: false,
        bones: Vec::new(),
        draft: None,
        hierarchy: Vec::new(),
        in_hierarchy_block: false,
    };
    let mut section = Section::Preamble;
    let mut last_line = 0;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        last_line = line;
        let content = raw.trim().trim_start_matches('\u{feff}');
        if content.is_empty() || content.starts_with('#') {
            continue;
        }
        let tokens: Vec<&str> = content.split_whitespace().collect();
        let key = tokens[0].to_ascii_lowercase();
        if let Some(keyword) = key.strip_prefix(':') {
            if section == Section::Bonedata && p.draft.is_some() {
                return Err(src.expected(line, "'end' of the bone", &format!("'{}'", tokens[0])));
            }
            section = match keyword {
                "units" => Section::Units,
                "documentation" => Section::Documentation,
                "root" => {
                    p.seen_root = true;
                    Section::Root
                }
                "bonedata" => {
                    p.seen_bonedata = true;
                    Section::Bonedata
                }
                "hierarchy" => {
                    p.seen_hierarchy = true;
                    Section::Hierarchy
                }
                _ => Section::Other,
            };
            continue;
        }
        let rest = &tokens[1..];
        match section {
            Section::Units => p.units(line, &key, rest)?,
            Section::Root => p.root(line, &key, rest)?,
            Section::Bonedata => p.bone_line(line, &key, rest, &tokens)?,
            Section::Hierarchy => p.hierarchy_line(line, &tokens)?,
            Section::Documentation | Section::Other => {}
            Section::Preamble => {
                return Err(src.expected(line, "a ':' keyword such as :units or :root", &format!("'{}'", tokens[0])))
            }
        }
    }
    let end = last_line + 1;
    if p.draft.is_some() {
        return Err(src.expected(end, "'end' of the bone", "end of file"));
    }
    if p.in_hierarchy_block {
        return Err(src.expected(end, "'end' of :hierarchy", "end of file"));
    }
    for (seen, name) in [(p.seen_root, ":root"), (p.seen_bonedata, ":bonedata"), (p.seen_hierarchy, ":hierarchy")] {
        if !seen {
            return Err(src.err(end, ParseError::MissingSection { section: format!("section {name}") }));
        }
    }
    let root_order = p
        .root_order
        .clone()
        .ok_or_else(|| src.err(end, ParseError::MissingSection { section: "'order' in :root".to_string() }))?;
    let to_rad = |v: f32| if p.degrees { v.to_radians() } else { v };
    let o = p.root_orientation;
    let root_bone = Bone {
        name: "root".to_string(),
        line: 1,
        direction: Vec3::ZERO,
        length: 0.0,
        c: ordered_rotation([to_rad(o[0]), to_rad(o[1]), to_rad(o[2])], p.root_axis),
        dofs: root_order,
    };
    let mut bones = vec![root_bone];
    bones.append(&mut p.bones);
    let index: HashMap<String, usize> = bones.iter().enumerate().map(|(i, b)| (b.name.clone(), i)).collect();
    let mut parent = vec![None; bones.len()];
    let mut children = vec![Vec::new(); bones.len()];
    for (line, names) in &p.hierarchy {
        let lookup = |n: &String| {
            index.get(n).copied().ok_or_else(|| src.err(*line, ParseError::UnknownBone { name: n.clone() }))
        };
        let a = lookup(&names[0])?;
        for n in &names[1..] {
            let b = lookup(n)?;
            if b == 0 || parent[b].is_some() || b == a {
                return Err(src.invalid(*line, format!("bone '{n}' is given a second parent (or is the root)")));
            }
            parent[b] = Some(a);
            children[a].push(b);
        }
    }
    Ok(Asf {
        length_unit: p.length_unit,
        degrees: p.degrees,
        root: Root { position: p.root_position },
        bones,
        parent,
        children,
        index,
    })
}
