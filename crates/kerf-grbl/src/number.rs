//! Numbers as grbl prints and reads them (`print.c`, `nuts_bolts.c`).
//!
//! grbl prints a float by scaling, adding 0.5 and truncating, so halves round
//! away from zero; a value printed with zero decimals shows no decimal point;
//! a negative value that rounds to zero keeps its sign (`-0.000`), exactly as
//! grbl's `printFloat` does. Coordinates have 3 decimals in mm (4 in inches),
//! rates 0 decimals in mm/min (1 in inches), settings 3, spindle speed 0.

use std::fmt::Write;

/// grbl's `N_DECIMAL_COORDVALUE_MM`.
pub const COORD_DECIMALS_MM: u8 = 3;
/// grbl's `N_DECIMAL_COORDVALUE_INCH`.
pub const COORD_DECIMALS_INCH: u8 = 4;
/// grbl's `N_DECIMAL_RATEVALUE_MM`.
pub const RATE_DECIMALS_MM: u8 = 0;
/// grbl's `N_DECIMAL_RATEVALUE_INCH`.
pub const RATE_DECIMALS_INCH: u8 = 1;
/// grbl's `N_DECIMAL_SETTINGVALUE`.
pub const SETTING_DECIMALS: u8 = 3;
/// grbl's `N_DECIMAL_RPMVALUE`.
pub const RPM_DECIMALS: u8 = 0;

pub const MM_PER_INCH: f64 = 25.4;

/// Appends `value` with `decimals` digits after the point, as grbl's
/// `printFloat`. Non-finite values (never produced by kerf) print as `0`.
pub fn write_fixed(out: &mut String, value: f64, decimals: u8) {
    if !value.is_finite() {
        out.push('0');
        return;
    }
    let mut n = value;
    // A sign for every negative value, as grbl's printFloat (-0.00008 is
    // "-0.000"), and for negative zero too, which is what "-0.000" reads
    // back as: so a printed report read and printed again is the same text
    // (fuzz target grbl_board_output).
    if n.is_sign_negative() {
        out.push('-');
        n = -n;
    }
    let decimals = decimals.min(9);
    let scaled = (n * 10f64.powi(i32::from(decimals)) + 0.5).floor();
    if scaled >= 1e18 {
        // Beyond grbl's range; print plainly rather than wrap.
        let _ = write!(out, "{:.*}", usize::from(decimals), n);
        return;
    }
    let digits = format!("{}", scaled as u64);
    let d = usize::from(decimals);
    if d == 0 {
        out.push_str(&digits);
        return;
    }
    let padded = if digits.len() <= d {
        format!("{}{}", "0".repeat(d + 1 - digits.len()), digits)
    } else {
        digits
    };
    let (int, frac) = padded.split_at(padded.len() - d);
    out.push_str(int);
    out.push('.');
    out.push_str(frac);
}

pub fn fixed(value: f64, decimals: u8) -> String {
    let mut s = String::new();
    write_fixed(&mut s, value, decimals);
    s
}

/// A coordinate in mm, printed in mm (3 decimals) or inches (4 decimals).
pub fn write_coord(out: &mut String, value_mm: f64, inches: bool) {
    if inches {
        write_fixed(out, value_mm / MM_PER_INCH, COORD_DECIMALS_INCH)
    } else {
        write_fixed(out, value_mm, COORD_DECIMALS_MM)
    }
}

/// A rate in mm/min, printed in mm/min (0 decimals) or inch/min (1 decimal).
pub fn write_rate(out: &mut String, value_mm_min: f64, inches: bool) {
    if inches {
        write_fixed(out, value_mm_min / MM_PER_INCH, RATE_DECIMALS_INCH)
    } else {
        write_fixed(out, value_mm_min, RATE_DECIMALS_MM)
    }
}

/// Comma-separated coordinates, as grbl's `report_util_axis_values`.
pub fn write_axes(out: &mut String, values_mm: &[f64], inches: bool) {
    for (i, v) in values_mm.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        write_coord(out, *v, inches);
    }
}

/// grbl's `read_float`: an optional sign, digits with at most one point, no
/// exponent. Returns the value and the number of bytes read, or None when no
/// digit was found.
pub fn read_float(text: &[u8]) -> Option<(f64, usize)> {
    let mut i = 0;
    let mut negative = false;
    match text.first() {
        Some(b'-') => {
            negative = true;
            i = 1;
        }
        Some(b'+') => i = 1,
        _ => {}
    }
    let start_digits = i;
    let mut seen_point = false;
    let mut digits = 0usize;
    while let Some(&c) = text.get(i) {
        if c.is_ascii_digit() {
            digits += 1;
        } else if c == b'.' && !seen_point {
            seen_point = true;
        } else {
            break;
        }
        i += 1;
    }
    if digits == 0 {
        return None;
    }
    let body = std::str::from_utf8(&text[start_digits..i]).ok()?;
    let body = body.strip_suffix('.').unwrap_or(body);
    let body = if body.starts_with('.') {
        format!("0{body}")
    } else {
        body.to_string()
    };
    let v: f64 = body.parse().ok()?;
    Some((if negative { -v } else { v }, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(value: f64, decimals: u8, expected: &str) {
        assert_eq!(
            fixed(value, decimals),
            expected,
            "{value} with {decimals} decimals"
        );
    }

    #[test]
    fn prints_like_grbl_print_float() {
        check(0.0, 3, "0.000");
        check(1.5, 3, "1.500");
        check(-10.0, 3, "-10.000");
        check(0.0005, 3, "0.001");
        check(0.00049, 3, "0.000");
        check(-0.0001, 3, "-0.000");
        check(123.4567, 3, "123.457");
        check(500.0, 0, "500");
        check(0.0, 0, "0");
        check(0.4, 0, "0");
        check(1000.0, 0, "1000");
        check(0.01, 3, "0.010");
        check(0.002, 3, "0.002");
        check(250.0, 3, "250.000");
        check(0.05, 1, "0.1");
        check(f64::NAN, 3, "0");
    }

    #[test]
    fn inches_use_four_decimals_for_coordinates_and_one_for_rates() {
        let mut s = String::new();
        write_coord(&mut s, 25.4, true);
        s.push(' ');
        write_rate(&mut s, 254.0, true);
        assert_eq!(s, "1.0000 10.0");
    }

    #[test]
    fn reads_floats_like_grbl_read_float() {
        assert_eq!(read_float(b"12.5=x"), Some((12.5, 4)));
        assert_eq!(read_float(b"-.5"), Some((-0.5, 3)));
        assert_eq!(read_float(b"+3."), Some((3.0, 3)));
        assert_eq!(read_float(b"7"), Some((7.0, 1)));
        assert_eq!(read_float(b"1.2.3"), Some((1.2, 3)));
        assert_eq!(read_float(b"."), None);
        assert_eq!(read_float(b"-"), None);
        assert_eq!(read_float(b"x"), None);
        assert_eq!(read_float(b""), None);
        assert_eq!(read_float(b"1e5"), Some((1.0, 1)));
    }
}
