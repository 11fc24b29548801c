//! Expressions as in ngspice B-sources and `.param`: `+ - * / ^ **`, unary
//! `- + !`, comparisons, `&& ||`, the ternary `?:`, `V(a)`, `V(a,b)`, function
//! calls and parameter names.
//!
//! Precedence, lowest first (checked against ngspice 39): `?:`, `||`, `&&`,
//! comparisons (`== != < <= > >=`), `+ -`, `* /`, unary `- + !`, `^`/`**`
//! (left-associative: `2^3^2 = 64`; `-2^2 = -4`).
//!
//! Lexemes are recognised with `nom`; the precedence climbing is plain
//! recursion so that every failure carries a precise message.

use crate::lex::number_prefix;
use nom::{
    bytes::complete::{tag, take_while, take_while1},
    character::complete::{multispace0, satisfy},
    combinator::recognize,
    sequence::pair,
    IResult, Parser,
};

/// Offsets are card-text offsets (converted to file spans by the card parser).
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub lo: usize,
    pub hi: usize,
    /// Height of the tree (1 for a leaf).
    pub depth: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    Neg,
    Plus,
    Not,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::And => "&&",
            BinOp::Or => "||",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    Num(f64),
    /// A parameter, function argument or constant (`pi`, `e`), lower-cased.
    Ident(String),
    /// `V(a)` or `V(a,b)`; node names lower-cased. Offsets of the node names.
    Voltage {
        pos: String,
        neg: Option<String>,
        pos_at: (usize, usize),
        neg_at: Option<(usize, usize)>,
    },
    /// `I(name)`: parsed so that elaboration can say why it is not allowed.
    Current(String),
    Unary(UnOp, Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    Ternary(Box<Expr>, Box<Expr>, Box<Expr>),
    /// A function call, name lower-cased.
    Call(String, Vec<Expr>),
}

/// A parse failure at card-text offset `lo..hi`.
#[derive(Debug, Clone, PartialEq)]
pub struct ExprError {
    pub lo: usize,
    pub hi: usize,
    pub msg: String,
    pub help: Option<String>,
}

/// Maximum nesting depth of an expression (parentheses, unary operators,
/// calls). Deeper input is rejected instead of overflowing the stack.
pub const MAX_DEPTH: usize = 200;

/// Maximum height of an expression tree. Operator chains such as
/// `1+1+…+1` are parsed by a loop but make a tree as deep as they are long,
/// and every later pass (elaboration, evaluation, dropping) recurses on it.
pub const MAX_TREE_DEPTH: usize = 500;

struct P<'a> {
    full: &'a str,
    base: usize,
    depth: usize,
}

type R<'a, T> = Result<(&'a str, T), ExprError>;

fn ws(i: &str) -> &str {
    let r: IResult<&str, &str> = multispace0(i);
    r.map(|(rest, _)| rest).unwrap_or(i)
}

fn ident(i: &str) -> IResult<&str, &str> {
    recognize(pair(
        satisfy(|c| c.is_ascii_alphabetic() || c == '_'),
        take_while(|c: char| c.is_ascii_alphanumeric() || c == '_'),
    ))
    .parse(i)
}

fn node_name(i: &str) -> IResult<&str, &str> {
    take_while1(|c: char| !c.is_whitespace() && !matches!(c, ',' | '(' | ')' | '{' | '}')).parse(i)
}

fn op<'a>(i: &'a str, ops: &[&'static str]) -> Option<(&'a str, &'static str)> {
    for o in ops {
        let r: IResult<&str, &str> = tag(*o).parse(i);
        if let Ok((rest, _)) = r {
            return Some((rest, o));
        }
    }
    None
}

impl<'a> P<'a> {
    fn off(&self, i: &str) -> usize {
        self.base + (self.full.len() - i.len())
    }

    fn err<T>(&self, i: &str, len: usize, msg: impl Into<String>, help: Option<&str>) -> R<'a, T> {
        let lo = self.off(i);
        Err(ExprError {
            lo,
            hi: lo + len.max(1).min(i.len().max(1)),
            msg: msg.into(),
            help: help.map(str::to_string),
        })
    }

    fn enter(&mut self, i: &str) -> Result<(), ExprError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let lo = self.off(i);
            return Err(ExprError {
                lo,
                hi: lo + 1,
                msg: format!("expression nested deeper than {MAX_DEPTH} levels"),
                help: Some("split it with .param or .func".into()),
            });
        }
        Ok(())
    }

    fn node(&self, kind: ExprKind, start: &str, end: &str) -> Expr {
        let depth = 1 + match &kind {
            ExprKind::Unary(_, a) => a.depth,
            ExprKind::Binary(_, a, b) => a.depth.max(b.depth),
            ExprKind::Ternary(a, b, c) => a.depth.max(b.depth).max(c.depth),
            ExprKind::Call(_, args) => args.iter().map(|a| a.depth).max().unwrap_or(0),
            _ => 0,
        };
        Expr {
            kind,
            lo: self.off(start),
            hi: self.off(end),
            depth,
        }
    }

    /// Rejects a tree that an operator chain made too deep.
    fn check_tree(&self, e: &Expr, at: &str) -> Result<(), ExprError> {
        if e.depth > MAX_TREE_DEPTH {
            let lo = self.off(at);
            return Err(ExprError {
                lo,
                hi: lo + at.chars().next().map_or(1, char::len_utf8),
                msg: format!("expression nested deeper than {MAX_TREE_DEPTH} levels"),
                help: Some("split a long chain of operators with .param or .func".into()),
            });
        }
        Ok(())
    }

    fn ternary(&mut self, i: &'a str) -> R<'a, Expr> {
        self.enter(i)?;
        let start = ws(i);
        let (i, c) = self.binary(start, 0)?;
        let j = ws(i);
        let out = if let Some(rest) = j.strip_prefix('?') {
            let (k, a) = self.ternary(rest)?;
            let k = ws(k);
            let Some(k) = k.strip_prefix(':') else {
                return self.err(k, 1, "expected `:` of the `?:` operator", None);
            };
            let (k, b) = self.ternary(k)?;
            let e = self.node(
                ExprKind::Ternary(Box::new(c), Box::new(a), Box::new(b)),
                start,
                k,
            );
            (k, e)
        } else {
            (i, c)
        };
        self.depth -= 1;
        Ok(out)
    }

    /// Binary levels: 0 `||`, 1 `&&`, 2 comparisons, 3 `+ -`, 4 `* /`.
    fn binary(&mut self, i: &'a str, level: usize) -> R<'a, Expr> {
        if level == 5 {
            return self.unary(i);
        }
        let start = ws(i);
        let (mut i, mut lhs) = self.binary(start, level + 1)?;
        loop {
            let j = ws(i);
            let found = match level {
                0 => op(j, &["||"]).map(|(r, _)| (r, BinOp::Or)),
                1 => op(j, &["&&"]).map(|(r, _)| (r, BinOp::And)),
                2 => op(j, &["==", "!=", "<=", ">=", "<>", "<", ">"]).map(|(r, o)| {
                    (
                        r,
                        match o {
                            "==" => BinOp::Eq,
                            "!=" | "<>" => BinOp::Ne,
                            "<=" => BinOp::Le,
                            ">=" => BinOp::Ge,
                            "<" => BinOp::Lt,
                            _ => BinOp::Gt,
                        },
                    )
                }),
                3 => op(j, &["+", "-"])
                    .map(|(r, o)| (r, if o == "+" { BinOp::Add } else { BinOp::Sub })),
                _ => {
                    // `**` is power, handled below `*`.
                    if j.starts_with("**") {
                        None
                    } else {
                        op(j, &["*", "/"])
                            .map(|(r, o)| (r, if o == "*" { BinOp::Mul } else { BinOp::Div }))
                    }
                }
            };
            let Some((rest, bop)) = found else { break };
            let r = ws(rest);
            if r.is_empty() || r.starts_with([')', '}', ',', ':']) {
                return self.err(
                    j,
                    j.len() - rest.len(),
                    format!("`{}` needs a right-hand operand", bop.symbol()),
                    Some("write an operand after the operator, or remove the operator"),
                );
            }
            let (rest, rhs) = self.binary(rest, level + 1)?;
            lhs = self.node(
                ExprKind::Binary(bop, Box::new(lhs), Box::new(rhs)),
                start,
                rest,
            );
            self.check_tree(&lhs, j)?;
            i = rest;
        }
        Ok((i, lhs))
    }

    fn unary(&mut self, i: &'a str) -> R<'a, Expr> {
        let start = ws(i);
        let u = if let Some(r) = start.strip_prefix('-') {
            Some((r, UnOp::Neg))
        } else if let Some(r) = start.strip_prefix('+') {
            Some((r, UnOp::Plus))
        } else if start.starts_with("!=") {
            None
        } else {
            start.strip_prefix('!').map(|r| (r, UnOp::Not))
        };
        if let Some((rest, u)) = u {
            self.enter(start)?;
            let (rest, e) = self.unary(rest)?;
            self.depth -= 1;
            return Ok((
                rest,
                self.node(ExprKind::Unary(u, Box::new(e)), start, rest),
            ));
        }
        self.power(start)
    }

    fn power(&mut self, i: &'a str) -> R<'a, Expr> {
        let start = ws(i);
        let (mut i, mut lhs) = self.primary(start)?;
        loop {
            let j = ws(i);
            let Some((rest, _)) = op(j, &["**", "^"]) else {
                break;
            };
            // The exponent may carry a sign: `x^-1`.
            let (rest, rhs) = self.pow_operand(rest)?;
            lhs = self.node(
                ExprKind::Binary(BinOp::Pow, Box::new(lhs), Box::new(rhs)),
                start,
                rest,
            );
            self.check_tree(&lhs, j)?;
            i = rest;
        }
        Ok((i, lhs))
    }

    fn pow_operand(&mut self, i: &'a str) -> R<'a, Expr> {
        let start = ws(i);
        let u = if let Some(r) = start.strip_prefix('-') {
            Some((r, UnOp::Neg))
        } else {
            start.strip_prefix('+').map(|r| (r, UnOp::Plus))
        };
        if let Some((rest, u)) = u {
            self.enter(start)?;
            let (rest, e) = self.pow_operand(rest)?;
            self.depth -= 1;
            return Ok((
                rest,
                self.node(ExprKind::Unary(u, Box::new(e)), start, rest),
            ));
        }
        self.primary(start)
    }

    fn args(&mut self, i: &'a str, name: &str) -> R<'a, Vec<Expr>> {
        // `i` is just after `(`.
        let mut args = Vec::new();
        let mut i = ws(i);
        if let Some(r) = i.strip_prefix(')') {
            return Ok((r, args));
        }
        loop {
            let (rest, e) = self.ternary(i)?;
            args.push(e);
            let rest = ws(rest);
            if let Some(r) = rest.strip_prefix(',') {
                i = r;
            } else if let Some(r) = rest.strip_prefix(')') {
                return Ok((r, args));
            } else if rest.is_empty() {
                return self.err(
                    rest,
                    1,
                    format!("missing `)` to close the call of `{name}`"),
                    None,
                );
            } else {
                return self.err(
                    rest,
                    1,
                    format!("expected `,` or `)` in the call of `{name}`"),
                    None,
                );
            }
        }
    }

    fn primary(&mut self, i: &'a str) -> R<'a, Expr> {
        let start = ws(i);
        let Some(c) = start.chars().next() else {
            return self.err(
                start,
                1,
                "expected an expression, found the end of the input",
                None,
            );
        };
        if c == '(' || c == '{' {
            let close = if c == '(' { ')' } else { '}' };
            self.enter(start)?;
            let (rest, e) = self.ternary(&start[1..])?;
            self.depth -= 1;
            let rest = ws(rest);
            let Some(rest) = rest.strip_prefix(close) else {
                if let Some(x) = rest.chars().next().filter(|x| !matches!(x, ')' | '}')) {
                    // Something follows the operand that cannot continue it.
                    return self.err(
                        rest,
                        x.len_utf8(),
                        format!("expected an operator or `{close}`, found `{x}`"),
                        Some("an operator may be missing here"),
                    );
                }
                let lo = self.off(start);
                return Err(ExprError {
                    lo,
                    hi: lo + 1,
                    msg: format!("unclosed `{c}`"),
                    help: Some(format!("add `{close}`")),
                });
            };
            // Keep the inner node but widen nothing: parentheses carry no meaning.
            return Ok((rest, e));
        }
        if c.is_ascii_digit() || c == '.' {
            let Some((v, rest)) = number_prefix(start) else {
                return self.err(start, 1, "malformed number", None);
            };
            return Ok((rest, self.node(ExprKind::Num(v), start, rest)));
        }
        if let Ok((rest, name)) = ident(start) {
            let lname = name.to_ascii_lowercase();
            let after = ws(rest);
            if let Some(inner) = after.strip_prefix('(') {
                if lname == "v" {
                    return self.voltage(start, inner);
                }
                if lname == "i" {
                    let inner_ws = ws(inner);
                    let (r, dev) = match node_name(inner_ws) {
                        Ok(x) => x,
                        Err(_) => {
                            return self.err(inner_ws, 1, "expected a device name in I(...)", None)
                        }
                    };
                    let r = ws(r);
                    let Some(r) = r.strip_prefix(')') else {
                        return self.err(r, 1, "expected `)` after the device name", None);
                    };
                    return Ok((
                        r,
                        self.node(ExprKind::Current(dev.to_ascii_lowercase()), start, r),
                    ));
                }
                self.enter(start)?;
                let (rest, mut args) = self.args(inner, &lname)?;
                self.depth -= 1;
                // ngspice accepts max(x) and min(x) of one value: x itself.
                if args.len() == 1 && matches!(lname.as_str(), "max" | "min") {
                    return Ok((rest, args.pop().expect("one argument")));
                }
                return Ok((rest, self.node(ExprKind::Call(lname, args), start, rest)));
            }
            return Ok((rest, self.node(ExprKind::Ident(lname), start, rest)));
        }
        let what = match c {
            ')' => "unexpected `)`",
            ',' => "unexpected `,`",
            _ => "expected a number, name, `(` or function call",
        };
        self.err(start, c.len_utf8(), what, None)
    }

    fn voltage(&mut self, start: &'a str, inner: &'a str) -> R<'a, Expr> {
        let p0 = ws(inner);
        let (r, pos) = match node_name(p0) {
            Ok(x) => x,
            Err(_) => return self.err(p0, 1, "expected a node name in V(...)", None),
        };
        let pos_at = (self.off(p0), self.off(r));
        let r = ws(r);
        let (r, neg, neg_at) = if let Some(r2) = r.strip_prefix(',') {
            let n0 = ws(r2);
            let (r3, neg) = match node_name(n0) {
                Ok(x) => x,
                Err(_) => return self.err(n0, 1, "expected a second node name in V(a,b)", None),
            };
            (
                ws(r3),
                Some(neg.to_ascii_lowercase()),
                Some((self.off(n0), self.off(r3))),
            )
        } else {
            (r, None, None)
        };
        let Some(r) = r.strip_prefix(')') else {
            return self.err(
                r,
                1,
                "expected `)` to close V(...)",
                Some("a voltage probe is V(node) or V(node1,node2)"),
            );
        };
        Ok((
            r,
            self.node(
                ExprKind::Voltage {
                    pos: pos.to_ascii_lowercase(),
                    neg,
                    pos_at,
                    neg_at,
                },
                start,
                r,
            ),
        ))
    }
}

/// Parses one expression from `text`, whose first byte is at card offset
/// `base`. Returns the expression and the unparsed rest (leading blanks
/// skipped).
pub fn parse_prefix(text: &str, base: usize) -> Result<(Expr, &str), ExprError> {
    let mut p = P {
        full: text,
        base,
        depth: 0,
    };
    let (rest, e) = p.ternary(text)?;
    Ok((e, ws(rest)))
}

/// Parses `text` as exactly one expression.
pub fn parse(text: &str, base: usize) -> Result<Expr, ExprError> {
    let (e, rest) = parse_prefix(text, base)?;
    if !rest.is_empty() {
        let lo = base + (text.len() - rest.len());
        let c = rest.chars().next().unwrap_or(' ');
        return Err(ExprError {
            lo,
            hi: lo + c.len_utf8(),
            msg: format!("unexpected `{c}` after the end of the expression"),
            help: if c.is_ascii_alphanumeric() || c == '(' {
                Some("an operator may be missing here".into())
            } else {
                None
            },
        });
    }
    Ok(e)
}

impl Expr {
    /// Visits every node (pre-order).
    pub fn walk(&self, f: &mut dyn FnMut(&Expr)) {
        f(self);
        match &self.kind {
            ExprKind::Unary(_, a) => a.walk(f),
            ExprKind::Binary(_, a, b) => {
                a.walk(f);
                b.walk(f);
            }
            ExprKind::Ternary(a, b, c) => {
                a.walk(f);
                b.walk(f);
                c.walk(f);
            }
            ExprKind::Call(_, args) => args.iter().for_each(|a| a.walk(f)),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn show(e: &Expr) -> String {
        match &e.kind {
            ExprKind::Num(v) => format!("{v}"),
            ExprKind::Ident(s) => s.clone(),
            ExprKind::Voltage { pos, neg, .. } => match neg {
                Some(n) => format!("V({pos},{n})"),
                None => format!("V({pos})"),
            },
            ExprKind::Current(d) => format!("I({d})"),
            ExprKind::Unary(u, a) => format!(
                "({}{})",
                match u {
                    UnOp::Neg => "-",
                    UnOp::Plus => "+",
                    UnOp::Not => "!",
                },
                show(a)
            ),
            ExprKind::Binary(o, a, b) => format!("({} {} {})", show(a), o.symbol(), show(b)),
            ExprKind::Ternary(a, b, c) => format!("({} ? {} : {})", show(a), show(b), show(c)),
            ExprKind::Call(n, args) => format!(
                "{n}({})",
                args.iter().map(show).collect::<Vec<_>>().join(", ")
            ),
        }
    }

    #[test]
    fn precedence_matches_ngspice() {
        let cases = [
            ("-2^2", "(-(2 ^ 2))"),
            ("2^3^2", "((2 ^ 3) ^ 2)"),
            ("2**3**2", "((2 ^ 3) ^ 2)"),
            ("1+2*3", "(1 + (2 * 3))"),
            ("a-b-c", "((a - b) - c)"),
            ("x^-1", "(x ^ (-1))"),
            ("a<b ? 1 : c ? 2 : 3", "((a < b) ? 1 : (c ? 2 : 3))"),
            ("a && b || c", "((a && b) || c)"),
            ("!a == b", "((!a) == b)"),
            ("3*pwr(V(v1,v2),0.4)", "(3 * pwr(V(v1,v2), 0.4))"),
            ("V(A)", "V(a)"),
            ("2k*1meg", "(2000 * 1000000)"),
            ("{a}+1", "(a + 1)"),
            ("pwl(x, 0,0, 1,1)", "pwl(x, 0, 0, 1, 1)"),
            ("2*--1", "(2 * (-(-1)))"),
            ("a != b", "(a != b)"),
        ];
        for (src, want) in cases {
            let e = parse(src, 0).unwrap_or_else(|e| panic!("{src}: {e:?}"));
            assert_eq!(show(&e), want, "{src}");
        }
    }

    #[test]
    fn errors_are_located() {
        let e = parse("1 + ", 10).unwrap_err();
        assert!(e.msg.contains("right-hand"), "{e:?}");
        let e = parse("(1 + 2", 0).unwrap_err();
        assert_eq!(e.lo, 0);
        let e = parse("1 2", 0).unwrap_err();
        assert_eq!(e.lo, 2);
        let e = parse("f(1,", 0).unwrap_err();
        assert!(e.msg.contains("expected"), "{e:?}");
        let deep = "(".repeat(10_000) + "1" + &")".repeat(10_000);
        let e = parse(&deep, 0).unwrap_err();
        assert!(e.msg.contains("nested"), "{e:?}");
        let deep = "-".repeat(100_000) + "1";
        assert!(parse(&deep, 0).is_err());
    }
}
