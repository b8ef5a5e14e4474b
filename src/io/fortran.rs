//! Fortran's E edit descriptor, the one number formatter of the Nastran files we write (F06
//! tables and OP4 matrices).

/// `x` in E format with `decimals` decimals and a signed exponent of at least two digits, as
/// Fortran writes it: `-1.2345678E+00`, `1.000000E-12`, `1.0E+100`.
pub(crate) fn e_format(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$E}");
    let (mantissa, exp) = s.split_once('E').unwrap_or((&s, "0"));
    let e: i32 = exp.parse().unwrap_or(0);
    format!(
        "{mantissa}E{}{:02}",
        if e < 0 { '-' } else { '+' },
        e.unsigned_abs()
    )
}

#[cfg(test)]
mod tests {
    use super::e_format;

    #[test]
    fn signed_two_digit_exponents_as_fortran_writes_them() {
        assert_eq!(e_format(-1.234_567_8, 7), "-1.2345678E+00");
        assert_eq!(e_format(1e-12, 6), "1.000000E-12");
        assert_eq!(e_format(0.0, 3), "0.000E+00");
        assert_eq!(e_format(1e100, 1), "1.0E+100");
    }
}
