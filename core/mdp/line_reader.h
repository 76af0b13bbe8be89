// Reads a text file line by line, from a plain file, an .xz file (decompressed on the
// fly with liblzma) or a string, with constant memory.
#ifndef OPPORTUNE_CORE_MDP_LINE_READER_H_
#define OPPORTUNE_CORE_MDP_LINE_READER_H_

#include <cstdio>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace opportune::mdp {

class LineReader {
 public:
  // Longer lines are an error: no format read here has them, and a hostile file (one
  // 1 GiB comment line in a small .xz) must not be buffered whole.
  static constexpr size_t kMaxLineBytes = size_t{1} << 20;

  static absl::StatusOr<std::unique_ptr<LineReader>> Open(const std::string& path);
  static std::unique_ptr<LineReader> FromString(std::string text, std::string name);
  ~LineReader();
  LineReader(const LineReader&) = delete;
  LineReader& operator=(const LineReader&) = delete;

  // The next line without its newline; false at the end. Fails on I/O or xz errors.
  absl::StatusOr<bool> Next(absl::string_view& line);
  int line_number() const { return line_number_; }
  // Polled every 64k lines; once it answers true, Next fails with CANCELLED.
  void set_should_stop(std::function<bool()> should_stop) {
    should_stop_ = std::move(should_stop);
  }
  const std::string& name() const { return name_; }

 private:
  LineReader() = default;
  absl::Status Fill();  // appends decoded bytes to buffer_

  std::string name_;
  FILE* file_ = nullptr;
  void* lzma_ = nullptr;  // lzma_stream*, when decompressing
  std::string input_;     // compressed bytes not yet decoded
  bool input_done_ = false;
  std::string buffer_;  // decoded text; lines are cut from buffer_[pos_]
  size_t pos_ = 0;
  bool eof_ = false;
  int line_number_ = 0;
  std::function<bool()> should_stop_;
};

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_LINE_READER_H_
