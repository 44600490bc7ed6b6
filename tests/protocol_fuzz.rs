//! The request parser and the argument readers every command uses (issue 11, fuzzing):
//! any bytes give a request or an error with a code, any value of an argument is read or
//! refused as `bad_argument` naming the command and the argument, lines come back whole
//! however the bytes are split, and every reply is one line of JSON.

use buyofu::daemon::protocol::{self, read_line, Code, ProtoError, ReadLine, Request, MAX_LINE};
use proptest::prelude::*;
use serde_json::{json, Map, Value};

fn any_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<f64>().prop_filter("finite", |f| f.is_finite()).prop_map(Value::from),
        prop_oneof![any::<String>(), "[a-z_ ]{0,8}", Just("x".repeat(257)), Just("é".repeat(200))]
            .prop_map(Value::from),
    ];
    leaf.prop_recursive(2, 8, 3, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..3).prop_map(Value::from),
            prop::collection::btree_map("[a-z]{1,4}", inner, 0..3)
                .prop_map(|m| Value::Object(m.into_iter().collect::<Map<String, Value>>())),
        ]
    })
}

fn object() -> impl Strategy<Value = Map<String, Value>> {
    prop::collection::btree_map(
        prop_oneof!["[a-z]{1,6}", Just("cmd".to_string()), Just("id".to_string())],
        any_value(),
        0..6,
    )
    .prop_map(|m| m.into_iter().collect())
}

fn bad_argument(e: &ProtoError, cmd: &str, key: &str) -> Result<(), TestCaseError> {
    prop_assert_eq!(e.code, Code::BadArgument);
    prop_assert!(e.message.starts_with(&format!("{cmd}: ")), "{}", e.message);
    prop_assert!(e.message.contains(key), "{}", e.message);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Any bytes: a request, or an error of the parser's codes; never a panic.
    #[test]
    fn any_bytes_parse_or_say_why(bytes in prop::collection::vec(any::<u8>(), 0..200), brace in any::<bool>()) {
        let mut line = if brace { b"{\"cmd\":".to_vec() } else { Vec::new() };
        line.extend_from_slice(&bytes);
        match Request::parse(&line) {
            Ok(r) => prop_assert!(!r.args.contains_key("cmd") && !r.args.contains_key("id")),
            Err(bad) => {
                prop_assert!(matches!(bad.error.code, Code::BadJson | Code::NotObject | Code::MissingCmd));
                prop_assert!(!bad.error.message.is_empty());
            }
        }
    }

    /// Any JSON object: its `cmd` and `id` taken out, the rest kept as arguments; an id
    /// is kept even when the command is missing.
    #[test]
    fn objects_parse_into_cmd_id_and_args(obj in object()) {
        let text = Value::Object(obj.clone()).to_string();
        match Request::parse(text.as_bytes()) {
            Ok(r) => {
                prop_assert_eq!(Some(&Value::String(r.cmd.clone())), obj.get("cmd"));
                prop_assert_eq!(r.id.as_ref(), obj.get("id"));
                let mut rest = obj.clone();
                rest.remove("cmd");
                rest.remove("id");
                prop_assert_eq!(r.args, rest);
            }
            Err(bad) => {
                prop_assert_eq!(bad.error.code, Code::MissingCmd);
                prop_assert!(!obj.get("cmd").is_some_and(Value::is_string));
                prop_assert_eq!(bad.id.as_ref(), obj.get("id"));
            }
        }
    }

    /// Every reader, any value: read as what it is, or refused as bad_argument naming
    /// the command and the argument. Null counts as absent.
    #[test]
    fn argument_readers_read_or_refuse(v in any_value(), known in any::<bool>()) {
        let r = Request::parse(json!({"cmd": "c.x", "k": v.clone()}).to_string().as_bytes()).unwrap();
        let absent = v.is_null();
        match r.str("k") {
            Ok(s) => prop_assert!(v.as_str() == Some(s) && !s.trim().is_empty() && s.len() <= 256),
            Err(e) => bad_argument(&e, "c.x", "\"k\"")?,
        }
        match r.opt_str("k") {
            Ok(None) => prop_assert!(absent),
            Ok(Some(s)) => prop_assert_eq!(v.as_str(), Some(s)),
            Err(e) => bad_argument(&e, "c.x", "\"k\"")?,
        }
        match r.u64("k") {
            Ok(n) => prop_assert_eq!(v.as_u64(), Some(n)),
            Err(e) => bad_argument(&e, "c.x", "\"k\"")?,
        }
        match r.opt_u64("k") {
            Ok(None) => prop_assert!(absent),
            Ok(Some(n)) => prop_assert_eq!(v.as_u64(), Some(n)),
            Err(e) => bad_argument(&e, "c.x", "\"k\"")?,
        }
        match r.opt_bool("k") {
            Ok(b) => prop_assert_eq!(b, v.as_bool()),
            Err(e) => bad_argument(&e, "c.x", "\"k\"")?,
        }
        match r.opt_part("k") {
            Ok(Some(p)) => prop_assert_eq!(v.as_str(), Some(p.name())),
            Ok(None) => prop_assert!(absent),
            Err(e) => bad_argument(&e, "c.x", "\"k\"")?,
        }
        match r.opt_choice("k", &["raw", "standardized"]) {
            Ok(Some(c)) => prop_assert_eq!(v.as_str(), Some(c)),
            Ok(None) => prop_assert!(absent),
            Err(e) => bad_argument(&e, "c.x", "\"k\"")?,
        }
        prop_assert_eq!(r.has("k"), !absent);
        let takes: &[&str] = if known { &["k"] } else { &["other"] };
        match r.allow(takes) {
            Ok(()) => prop_assert!(known),
            Err(e) => {
                prop_assert!(!known);
                bad_argument(&e, "c.x", "\"k\"")?;
            }
        }
    }

    /// Replies and errors are one line of JSON whatever they carry, class first, the id
    /// echoed.
    #[test]
    fn replies_are_one_json_line(id in prop::option::of(any_value()), msg in any::<String>(), fields in object()) {
        let e = ProtoError::new(Code::BadArgument, msg.clone());
        for line in [protocol::error_line(id.as_ref(), &e), protocol::line("ACK", id.as_ref(), &fields)] {
            prop_assert!(line.ends_with('\n') && !line[..line.len() - 1].contains('\n'), "{:?}", line);
            let v: Value = serde_json::from_str(&line).unwrap();
            prop_assert!(line.starts_with("{\"class\":"), "{}", line);
            prop_assert_eq!(v.get("id"), id.as_ref());
        }
    }

    /// However the bytes arrive, lines come back whole, without `\r\n`; one past the
    /// bound is too long.
    #[test]
    fn lines_come_back_whole(
        lines in prop::collection::vec(prop::collection::vec(any::<u8>().prop_filter("no newline", |b| *b != b'\n'), 0..300), 1..8),
        crlf in any::<bool>(),
        chunk in 1usize..64,
        long in prop::option::of(0usize..3),
    ) {
        let mut data = Vec::new();
        for l in &lines {
            data.extend_from_slice(l);
            data.extend_from_slice(if crlf { b"\r\n" } else { b"\n" });
        }
        if let Some(extra) = long {
            data.extend(std::iter::repeat_n(b'y', MAX_LINE + 1 + extra));
            data.push(b'\n');
        }
        let rt = tokio::runtime::Builder::new_current_thread().build().unwrap();
        rt.block_on(async {
            let mut r = tokio::io::BufReader::with_capacity(chunk, &data[..]);
            let mut buf = Vec::new();
            for l in &lines {
                buf.clear();
                prop_assert_eq!(read_line(&mut r, &mut buf).await.unwrap(), ReadLine::Line);
                let mut want = l.clone();
                if !crlf && want.last() == Some(&b'\r') {
                    want.pop();
                }
                prop_assert_eq!(&buf, &want);
            }
            buf.clear();
            let end = if long.is_some() { ReadLine::TooLong } else { ReadLine::Eof };
            prop_assert_eq!(read_line(&mut r, &mut buf).await.unwrap(), end);
            Ok(())
        })?;
    }
}
