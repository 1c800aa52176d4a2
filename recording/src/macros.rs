//! [`record_struct!`] and [`record_message!`]: one field list → schema, encoder, decoders.
//! The field kinds are described in [`crate::format`]; each is one arm per use in [`__field!`].

/// Implements [`CdrFields`](crate::CdrFields) for a struct from its field list (see
/// [`crate::format`] for the kinds):
///
/// ```ignore
/// record_struct! {
///     Counter as "rbf_arm/Counter", new Counter::EMPTY;
///     {
///         /// counter name
///         name: text,
///         value: u64,
///     }
/// }
/// ```
#[macro_export]
macro_rules! record_struct {
    (
        $T:ident as $name:literal, new $new:expr;
        { $( $(#[doc = $doc:literal])* $f:ident : $kind:ident $( ( $($arg:tt)* ) )? ),* $(,)? }
    ) => {
        impl $crate::CdrFields for $T {
            const SCHEMA_NAME: &'static str = $name;
            fn definition(nested: &mut Vec<(&'static str, String)>) -> String {
                let _ = &nested;
                let mut s = String::new();
                $(
                    let ros: String = $crate::__field!(@ros $kind ($($($arg)*)?) nested);
                    $crate::format::push_line(&mut s, &ros, stringify!($f), &[$($doc),*]);
                )*
                s
            }
            #[inline]
            fn put_fields(&self, w: &mut $crate::cdr::CdrWriter<'_>) {
                let m = self;
                $( $crate::__field!(@put $kind ($($($arg)*)?) m, $f, w); )*
            }
            #[inline]
            fn take_fields(
                r: &mut $crate::cdr::CdrReader<'_>,
            ) -> Result<Self, $crate::cdr::DecodeError> {
                let mut m: $T = $new;
                $( $crate::__field!(@take $kind ($($($arg)*)?) m, $f, r); )*
                Ok(m)
            }
            fn from_json(v: &$crate::format::Value) -> Result<Self, $crate::cdr::DecodeError> {
                let mut m: $T = $new;
                $( $crate::__field!(@json $kind ($($($arg)*)?) m, $f, v); )*
                Ok(m)
            }
        }
    };
}

/// Implements [`CdrFields`](crate::CdrFields) and [`Recordable`](crate::Recordable) for a wire
/// message: its type name, topic, the value decoding starts from, its log time and sequence,
/// then its field list (as in [`record_struct!`]).
///
/// ```ignore
/// record_message! {
///     OperatorRequest as "rbf_arm/msg/OperatorRequest" on services::OPERATOR,
///     new OperatorRequest { seq: 0, publish_mono_ns: 0, command: 0, reserved: 0, mac: 0 },
///     log_time |m| Some(m.publish_mono_ns), sequence |_m| None;
///     { seq: u64, publish_mono_ns: u64, command: u32 }
/// }
/// ```
#[macro_export]
macro_rules! record_message {
    (
        $T:ident as $name:literal on $topic:expr, new $new:expr,
        log_time |$lm:ident| $log:expr, sequence |$sm:ident| $seq:expr;
        { $($fields:tt)* }
    ) => {
        $crate::record_struct! { $T as $name, new $new; { $($fields)* } }
        impl $crate::Recordable for $T {
            const TOPIC: &'static str = $topic;
            #[inline]
            fn publish_stamp_ns(&self) -> Option<u64> {
                let $lm = self;
                $log
            }
            #[inline]
            fn sequence(&self) -> Option<(u64, u64)> {
                let $sm = self;
                $seq
            }
        }
    };
}

/// One field kind's schema type (`@ros`), encoder (`@put`), decoder (`@take`) and old-JSON
/// decoder (`@json`). Internal to [`record_struct!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __field {
    // count(MAX): uint32 clamped to MAX when decoded.
    (@ros count ($max:expr) $n:ident) => {
        "uint32".to_string()
    };
    (@put count ($max:expr) $m:ident, $f:ident, $w:ident) => {
        $w.put::<u32>($m.$f)
    };
    (@take count ($max:expr) $m:ident, $f:ident, $r:ident) => {
        $m.$f = $r.get::<u32>(stringify!($f))?.min($max as u32)
    };
    (@json count ($max:expr) $m:ident, $f:ident, $v:ident) => {
        $m.$f = $crate::format::json_number::<u32>($v, stringify!($f))?.min($max as u32)
    };

    // cut(len): float64[] of the first `len` elements.
    (@ros cut ($len:ident) $n:ident) => {
        "float64[]".to_string()
    };
    (@put cut ($len:ident) $m:ident, $f:ident, $w:ident) => {
        $w.put_seq(&$m.$f[..$crate::format::cut_len(&$m.$f, $m.$len)])
    };
    (@take cut ($len:ident) $m:ident, $f:ident, $r:ident) => {
        $r.get_seq(stringify!($f), &mut $m.$f)?
    };
    (@json cut ($len:ident) $m:ident, $f:ident, $v:ident) => {
        $crate::format::json_floats($v, stringify!($f), &mut $m.$f)?
    };

    // text: NUL-padded bytes as a string.
    (@ros text () $n:ident) => {
        "string".to_string()
    };
    (@put text () $m:ident, $f:ident, $w:ident) => {
        $w.put_str($crate::format::from_fixed(&$m.$f))
    };
    (@take text () $m:ident, $f:ident, $r:ident) => {
        $m.$f = $crate::format::to_fixed($r.get_str(stringify!($f))?)
    };
    (@json text () $m:ident, $f:ident, $v:ident) => {
        $m.$f = $crate::format::to_fixed($crate::format::json_str($v, stringify!($f))?)
    };

    // derived(|m| expr): a string computed from the message, skipped when decoded.
    (@ros derived (|$p:ident| $e:expr) $n:ident) => {
        "string".to_string()
    };
    (@put derived (|$p:ident| $e:expr) $m:ident, $f:ident, $w:ident) => {{
        let $p = $m;
        $w.put_str(AsRef::<str>::as_ref(&$e))
    }};
    (@take derived (|$p:ident| $e:expr) $m:ident, $f:ident, $r:ident) => {
        let _ = $r.get_str(stringify!($f))?;
    };
    (@json derived (|$p:ident| $e:expr) $m:ident, $f:ident, $v:ident) => {};

    // nested(Type, |m| iter): a sequence of another record_struct!.
    (@ros nested ($N:ty, |$p:ident| $e:expr) $n:ident) => {
        $crate::format::nested_type::<$N>($n)
    };
    (@put nested ($N:ty, |$p:ident| $e:expr) $m:ident, $f:ident, $w:ident) => {{
        let $p = $m;
        $w.put_len($e.count());
        for item in $e {
            $crate::CdrFields::put_fields(item, $w);
        }
    }};
    (@take nested ($N:ty, |$p:ident| $e:expr) $m:ident, $f:ident, $r:ident) => {
        let n = $r.get_len(stringify!($f), $m.$f.len())?;
        for slot in &mut $m.$f[..n] {
            *slot = <$N as $crate::CdrFields>::take_fields($r)?;
        }
    };
    (@json nested ($N:ty, |$p:ident| $e:expr) $m:ident, $f:ident, $v:ident) => {
        let items = $crate::format::json_array($v, stringify!($f), $m.$f.len())?;
        for (slot, item) in $m.$f.iter_mut().zip(items) {
            *slot = <$N as $crate::CdrFields>::from_json(item)?;
        }
    };

    // quintics(segments, joints): [segment][joint][k] flattened into float64[].
    (@ros quintics ($s:ident, $j:ident) $n:ident) => {
        "float64[]".to_string()
    };
    (@put quintics ($s:ident, $j:ident) $m:ident, $f:ident, $w:ident) => {
        $crate::format::put_quintics($w, &$m.$f, $m.$s, $m.$j)
    };
    (@take quintics ($s:ident, $j:ident) $m:ident, $f:ident, $r:ident) => {
        $crate::format::take_quintics($r, stringify!($f), &mut $m.$f, $m.$s, $m.$j)?
    };
    (@json quintics ($s:ident, $j:ident) $m:ident, $f:ident, $v:ident) => {
        $crate::format::json_quintics($v, stringify!($f), &mut $m.$f)?
    };

    // A primitive; `(optional)`: old JSON recordings may lack it; `(appended)`: the last
    // fields of a message, added after recordings existed, which those recordings lack.
    (@take $t:ident (appended) $m:ident, $f:ident, $r:ident) => {
        if let Some(v) = $r.get_appended::<$t>(stringify!($f))? {
            $m.$f = v;
        }
    };
    (@json $t:ident (appended) $m:ident, $f:ident, $v:ident) => {
        $crate::__field!(@json $t (optional) $m, $f, $v)
    };
    (@ros $t:ident ($($o:ident)?) $n:ident) => {
        <$t as $crate::cdr::Primitive>::ROS.to_string()
    };
    (@put $t:ident ($($o:ident)?) $m:ident, $f:ident, $w:ident) => {
        $w.put::<$t>($m.$f)
    };
    (@take $t:ident ($($o:ident)?) $m:ident, $f:ident, $r:ident) => {
        $m.$f = $r.get::<$t>(stringify!($f))?
    };
    (@json $t:ident (optional) $m:ident, $f:ident, $v:ident) => {
        if $v.get(stringify!($f)).is_some() {
            $m.$f = $crate::format::json_number::<$t>($v, stringify!($f))?;
        }
    };
    (@json $t:ident () $m:ident, $f:ident, $v:ident) => {
        $m.$f = $crate::format::json_number::<$t>($v, stringify!($f))?
    };
}
