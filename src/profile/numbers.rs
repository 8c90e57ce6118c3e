//! Numbers in profile errors: written as a person reads them, whatever their size.

/// A number as a message shows it: plainly where that is short, else in exponent form
/// (1e30 rather than thirty-one digits).
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `text` with each decimal number longer than 20 characters (`1000…0`, `0.000…01`, as
/// `{}` writes a huge or tiny f64) rewritten as [`num`] writes it.
pub fn tidy_numbers(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let start = i;
        // A number: an optional minus, digits, an optional fraction.
        let mut j = i + usize::from(b[i] == b'-');
        let digits = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        if j > digits && j + 1 < b.len() && b[j] == b'.' && b[j + 1].is_ascii_digit() {
            j += 1;
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
        }
        let after_word =
            start > 0 && (b[start - 1].is_ascii_alphanumeric() || b[start - 1] == b'.');
        if j > digits
            && j - start > 20
            && !after_word
            && let Ok(v) = text[start..j].parse::<f64>()
        {
            out.push_str(&num(v));
            i = j;
            continue;
        }
        let n = text[i..].chars().next().map_or(1, char::len_utf8);
        out.push_str(&text[i..i + n]);
        i += n;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_numbers_are_written_in_scientific_notation() {
        let huge = format!("got {}, and {}", 1e308, -1e-300);
        assert_eq!(tidy_numbers(&huge), "got 1e308, and -1e-300");
        let plain = "dp = 0.015625 at k = 6.283185307179586, ε ≤ 3.14";
        assert_eq!(tidy_numbers(plain), plain);
        assert_eq!(
            tidy_numbers("ids 12345678901234567890123 and x1234567890123456789012345"),
            "ids 1.2345678901234568e22 and x1234567890123456789012345"
        );
    }
}
