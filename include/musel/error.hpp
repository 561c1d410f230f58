#pragma once
/// The few exception types that callers catch. Parsers throw parse_error with located
/// diagnostics; semantic problems in a well-formed model throw model_error; the DCM's journal
/// throws journal_error.
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace musel {

/// One located message: `file:line:column: message`. line/column are 1-based, 0 if unknown.
struct diagnostic {
  std::string file;
  int line = 0;
  int column = 0;
  std::string message;

  /// "file:line:column: message", leaving out the parts that are unknown.
  std::string str() const;
};

/// A file could not be read as a model, costs table or trace. Holds at least one diagnostic.
class parse_error : public std::runtime_error {
 public:
  explicit parse_error(diagnostic d);
  explicit parse_error(std::vector<diagnostic> ds);
  const std::vector<diagnostic>& diagnostics() const noexcept { return diagnostics_; }

 private:
  std::vector<diagnostic> diagnostics_;
};

/// A model that is well-formed but invalid: nondeterminism, invalid costs, unknown names
/// passed through an API, alphabets that do not fit.
class model_error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The DCM's journal (musel/dcm/journal.hpp) cannot be used: its folder is locked by another
/// process, the file is not a journal or was written for another model, or a system call
/// failed. The message names the folder or file and what to do.
class journal_error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The closest name to `wanted` among `candidates` (Levenshtein distance at most a third of
/// the length, at least 2), or "" when nothing is close. Used for "did you mean" hints.
std::string nearest_name(const std::string& wanted, const std::vector<std::string>& candidates);

/// " (did you mean 'x'?)" or "" : ready to append to an error message. Names longer than
/// 200 characters get no hint (edit distances cost |a|·|b|), and only candidates of a length
/// within reach are compared.
std::string did_you_mean(const std::string& wanted, const std::vector<std::string>& candidates);

/// `text` quoted for an error message: shortened past 40 characters, control characters shown
/// as \xNN. Example: quote_for_message("a\tb") == "'a\x09b'".
std::string quote_for_message(std::string_view text);

/// `text` safe to print to a terminal, whole and unquoted: C0 control characters (ESC among
/// them), DEL and the C1 controls U+0080..U+009F shown as \xNN, so a name cannot move the
/// cursor, recolour or retitle the terminal of whoever reads it. Every name a person reads in
/// text output goes through it (`musel info` and the other text reports, warnings, errors).
/// Example: printable("a\x1b[31mb") == "a\\x1b[31mb".
std::string printable(std::string_view text);

}  // namespace musel
