//! The kinematic subset of a URDF, read leniently with `roxmltree`: links (name and
//! `<inertial>` mass and origin) and joints (name, type, parent, child, origin, axis,
//! limit, mimic). Everything else — visuals, collisions, materials, textures,
//! `<gazebo>`, `<transmission>`, `<ros2_control>`, unknown elements and attributes —
//! is skipped and counted by element name, never a reason to refuse the file.
//! Byte positions are kept (for messages and for patching origins in place); a line
//! number is counted only when a message needs one, so reading stays linear-time.

use crate::io::{line_of, InputError};
use std::collections::BTreeMap;
use std::ops::Range;

/// A joint's type, as written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Kind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
    /// `floating`, `planar` or anything else: fine anywhere but in the chain.
    Other(String),
}

impl Kind {
    /// Whether the joint is one of the chain's movable kinds.
    pub(crate) fn movable(&self) -> bool {
        matches!(self, Kind::Revolute | Kind::Continuous | Kind::Prismatic)
    }
}

/// Three numbers of an attribute and where their text is.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Triple {
    pub value: [f64; 3],
    /// Byte range of the attribute's value (inside the quotes); `None` when absent.
    pub range: Option<Range<usize>>,
}

/// A joint's `<origin>`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Origin {
    pub xyz: Triple,
    pub rpy: Triple,
    /// Byte offset of the `<origin` element; `None` when the joint has none.
    pub element: Option<usize>,
}

/// A joint's `<limit>`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Limit {
    pub lower: f64,
    pub upper: f64,
    /// The text of `lower` and `upper` (empty when absent), for exact degrees.
    pub text: [String; 2],
    pub effort: Option<f64>,
    pub velocity: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Joint {
    pub name: String,
    pub kind: Kind,
    pub parent: String,
    pub child: String,
    pub origin: Origin,
    /// Axis (default x, URDF's default), not yet normalised.
    pub axis: [f64; 3],
    /// Byte offset of the `<axis` element, or of the joint when it has none.
    pub axis_at: usize,
    pub limit: Option<Limit>,
    /// The joint it mimics.
    pub mimic: Option<String>,
    /// Byte offset of the `<joint` element.
    pub at: usize,
    /// Where an `<origin>` element would go (before the first child element) and the
    /// indentation of that line.
    pub insert_at: usize,
    pub indent: String,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Link {
    pub name: String,
    /// `<inertial>`: mass (kg) and centre of mass in the link frame (m).
    pub inertial: Option<(f64, [f64; 3])>,
    pub at: usize,
}

/// The kinematic subset of a URDF file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Description<'a> {
    pub text: &'a str,
    pub file: &'a str,
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    /// Byte offset of `</robot>` (where a new element can be added).
    pub end: usize,
    /// Skipped elements by name.
    pub skipped: BTreeMap<String, usize>,
}

impl Description<'_> {
    /// 1-based line of byte offset `at`.
    pub fn line(&self, at: usize) -> usize {
        line_of(self.text, at)
    }

    /// An error at byte `at`, field `field`.
    pub fn error(&self, at: usize, field: &str, message: impl Into<String>) -> InputError {
        InputError::at(self.file, self.line(at), Some(field), message)
    }

    /// What was skipped, as one note (`None` when nothing was).
    pub fn skipped_note(&self) -> Option<String> {
        if self.skipped.is_empty() {
            return None;
        }
        let list: Vec<String> = self
            .skipped
            .iter()
            .map(|(name, n)| format!("{n} <{name}>"))
            .collect();
        Some(format!("skipped (not kinematics): {}", list.join(", ")))
    }
}

/// Marks of unexpanded xacro in attribute values (and, in a file that is not even
/// XML without its macros, anywhere in the text).
const XACRO_MARKS: [&str; 3] = ["${", "$(", "<xacro:"];

/// The xacro error at byte `at`.
fn xacro_error(file: &str, text: &str, at: usize, mark: &str) -> InputError {
    InputError::at(
        file,
        line_of(text, at),
        None,
        format!("is a xacro file: expand it first (xacro {file} > robot.urdf); found '{mark}'"),
    )
}

/// The first unexpanded xacro in a parsed file: an element in the xacro namespace,
/// or `${…}`/`$(…)` in an attribute value. (Files expanded by xacro keep the
/// `xmlns:xacro` declaration and often `${…}` in comments: neither is a mark.)
fn unexpanded_xacro(doc: &roxmltree::Document) -> Option<(usize, String)> {
    doc.descendants().filter(Node::is_element).find_map(|n| {
        let in_xacro = n.tag_name().namespace().is_some_and(|ns| ns.contains("xacro"));
        if in_xacro {
            return Some((n.range().start, format!("<xacro:{}>", n.tag_name().name())));
        }
        n.attributes()
            .find_map(|a| ["${", "$("].into_iter().find(|m| a.value().contains(m)))
            .map(|m| (n.range().start, m.to_string()))
    })
}

type Node<'a, 'i> = roxmltree::Node<'a, 'i>;

/// Where messages point: the file and its text.
#[derive(Clone, Copy)]
struct Context<'a> {
    text: &'a str,
    file: &'a str,
}

impl Context<'_> {
    fn error(&self, at: usize, field: &str, message: impl Into<String>) -> InputError {
        InputError::at(self.file, line_of(self.text, at), Some(field), message)
    }

    /// A required attribute.
    fn required<'n>(&self, node: Node<'n, '_>, attribute: &str, field: &str) -> Result<&'n str, InputError> {
        node.attribute(attribute).ok_or_else(|| {
            self.error(
                node.range().start,
                field,
                format!("<{}> has no {attribute}=\"…\"", node.tag_name().name()),
            )
        })
    }

    /// An optional finite number.
    fn number(&self, node: Node, attribute: &str, field: &str) -> Result<Option<f64>, InputError> {
        let Some(text) = node.attribute(attribute) else {
            return Ok(None);
        };
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(self.error(
                node.range().start,
                field,
                format!("{attribute}=\"{text}\" is not a finite number"),
            )),
        }
    }

    /// Three finite numbers (`default` when the element or attribute is absent).
    fn triple(
        &self,
        node: Option<Node>,
        attribute: &str,
        default: [f64; 3],
        field: &str,
    ) -> Result<Triple, InputError> {
        let found = node.and_then(|n| {
            n.attributes()
                .find(|a| a.name() == attribute && a.namespace().is_none())
                .map(|a| (n, a))
        });
        let Some((node, attr)) = found else {
            return Ok(Triple {
                value: default,
                range: None,
            });
        };
        let text = attr.value();
        let values: Vec<Option<f64>> = text
            .split_whitespace()
            .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        match values.as_slice() {
            [Some(a), Some(b), Some(c)] => Ok(Triple {
                value: [*a, *b, *c],
                range: Some(attr.range_value()),
            }),
            _ => Err(self.error(
                node.range().start,
                field,
                format!("{attribute}=\"{text}\": expected three finite numbers"),
            )),
        }
    }
}

/// Read the kinematic subset of URDF `text` (named `file` in messages).
pub(crate) fn read<'a>(text: &'a str, file: &'a str) -> Result<Description<'a>, InputError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        match XACRO_MARKS
            .iter()
            .filter_map(|m| text.find(m).map(|at| (at, *m)))
            .min()
        {
            Some((at, mark)) => xacro_error(file, text, at, mark),
            None => InputError::at(file, e.pos().row as usize, None, format!("malformed URDF: {e}")),
        }
    })?;
    if let Some((at, mark)) = unexpanded_xacro(&doc) {
        return Err(xacro_error(file, text, at, &mark));
    }
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(InputError::at(
            file,
            line_of(text, root.range().start),
            None,
            format!(
                "the root element is <{}>, not <robot>: not a URDF",
                root.tag_name().name()
            ),
        ));
    }
    let ctx = Context { text, file };
    let range = root.range();
    // `</robot>` (or the end of `<robot/>`, which has no children to keep).
    let end = text[..range.end]
        .rfind("</")
        .filter(|&at| at > range.start)
        .unwrap_or(range.end);
    let mut out = Description {
        text,
        file,
        name: root.attribute("name").unwrap_or("").to_string(),
        links: Vec::new(),
        joints: Vec::new(),
        end,
        skipped: BTreeMap::new(),
    };
    for child in elements(root) {
        match child.tag_name().name() {
            "link" => out.links.push(link(ctx, child, &mut out.skipped)?),
            "joint" => out.joints.push(joint(ctx, child, &mut out.skipped)?),
            other => skip(&mut out.skipped, other),
        }
    }
    Ok(out)
}

fn skip(skipped: &mut BTreeMap<String, usize>, name: &str) {
    *skipped.entry(name.to_string()).or_default() += 1;
}

fn elements<'a, 'i>(node: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children().filter(Node::is_element)
}

fn link(ctx: Context, node: Node, skipped: &mut BTreeMap<String, usize>) -> Result<Link, InputError> {
    let name = ctx.required(node, "name", "link")?.to_string();
    let field = |f: &str| format!("link '{name}'.{f}");
    let mut inertial = None;
    for child in elements(node) {
        if child.tag_name().name() != "inertial" {
            skip(skipped, child.tag_name().name());
            continue;
        }
        let mut mass = None;
        let mut origin = None;
        for part in elements(child) {
            match part.tag_name().name() {
                "mass" => mass = ctx.number(part, "value", &field("inertial.mass"))?,
                "origin" => origin = Some(part),
                other => skip(skipped, other),
            }
        }
        let com = ctx.triple(origin, "xyz", [0.0; 3], &field("inertial.origin.xyz"))?;
        if let Some(mass) = mass {
            if mass < 0.0 {
                return Err(ctx.error(
                    child.range().start,
                    &field("inertial.mass"),
                    format!("mass {mass} is negative"),
                ));
            }
            inertial = Some((mass, com.value));
        }
    }
    Ok(Link {
        name,
        inertial,
        at: node.range().start,
    })
}

fn joint(ctx: Context, node: Node, skipped: &mut BTreeMap<String, usize>) -> Result<Joint, InputError> {
    let name = ctx.required(node, "name", "joint")?.to_string();
    let field = |f: &str| format!("joint '{name}'.{f}");
    let kind = match node.attribute("type").unwrap_or("") {
        "revolute" => Kind::Revolute,
        "continuous" => Kind::Continuous,
        "prismatic" => Kind::Prismatic,
        "fixed" => Kind::Fixed,
        other => Kind::Other(other.to_string()),
    };
    let (mut parent, mut child) = (None, None);
    let (mut origin, mut axis, mut limit, mut mimic) = (None, None, None, None);
    let mut first_child = None;
    for part in elements(node) {
        first_child.get_or_insert(part);
        match part.tag_name().name() {
            "parent" => parent = Some(ctx.required(part, "link", &field("parent"))?.to_string()),
            "child" => child = Some(ctx.required(part, "link", &field("child"))?.to_string()),
            "origin" => origin = Some(part),
            "axis" => axis = Some(part),
            "limit" => limit = Some(part),
            "mimic" => mimic = Some(ctx.required(part, "joint", &field("mimic"))?.to_string()),
            other => skip(skipped, other),
        }
    }
    let missing = |what: &str| {
        ctx.error(
            node.range().start,
            &field(what),
            format!("the joint has no <{what} link=\"…\"/>"),
        )
    };
    let parent = parent.ok_or_else(|| missing("parent"))?;
    let child = child.ok_or_else(|| missing("child"))?;
    let limit = match limit {
        None => None,
        Some(l) => {
            let text = |a: &str| l.attribute(a).unwrap_or("").trim().to_string();
            Some(Limit {
                lower: ctx.number(l, "lower", &field("limit.lower"))?.unwrap_or(0.0),
                upper: ctx.number(l, "upper", &field("limit.upper"))?.unwrap_or(0.0),
                text: [text("lower"), text("upper")],
                effort: ctx.number(l, "effort", &field("limit.effort"))?,
                velocity: ctx.number(l, "velocity", &field("limit.velocity"))?,
            })
        }
    };
    let axis_triple = ctx.triple(axis, "xyz", [1.0, 0.0, 0.0], &field("axis"))?;
    let (insert_at, indent) = match first_child {
        Some(c) => {
            let at = c.range().start;
            let line_start = ctx.text[..at].rfind('\n').map_or(0, |n| n + 1);
            let before = &ctx.text[line_start..at];
            let indent = if before.trim().is_empty() {
                before.to_string()
            } else {
                String::new()
            };
            (at, indent)
        }
        None => (node.range().start, String::new()),
    };
    Ok(Joint {
        origin: Origin {
            xyz: ctx.triple(origin, "xyz", [0.0; 3], &field("origin.xyz"))?,
            rpy: ctx.triple(origin, "rpy", [0.0; 3], &field("origin.rpy"))?,
            element: origin.map(|o| o.range().start),
        },
        axis: axis_triple.value,
        axis_at: axis.map_or(node.range().start, |a| a.range().start),
        name,
        kind,
        parent,
        child,
        limit,
        mimic,
        at: node.range().start,
        insert_at,
        indent,
    })
}
