#include "core/mdp/line_reader.h"

#include <lzma.h>

#include <cstring>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace opportune::mdp {
namespace {
constexpr size_t kChunk = size_t{1} << 20;
}  // namespace

absl::StatusOr<std::unique_ptr<LineReader>> LineReader::Open(const std::string& path) {
  std::unique_ptr<LineReader> r(new LineReader());
  r->name_ = path;
  r->file_ = std::fopen(path.c_str(), "rb");
  if (r->file_ == nullptr) {
    return absl::NotFoundError(
        absl::StrCat("cannot open `", path, "`: ", std::strerror(errno)));
  }
  if (absl::EndsWith(path, ".xz")) {
    auto* stream = new lzma_stream;
    *stream = LZMA_STREAM_INIT;
    if (lzma_stream_decoder(stream, UINT64_MAX, 0) != LZMA_OK) {
      delete stream;
      return absl::InternalError("cannot initialize the xz decoder");
    }
    r->lzma_ = stream;
  }
  return r;
}

std::unique_ptr<LineReader> LineReader::FromString(std::string text, std::string name) {
  std::unique_ptr<LineReader> r(new LineReader());
  r->name_ = std::move(name);
  r->buffer_ = std::move(text);
  r->eof_ = true;
  return r;
}

LineReader::~LineReader() {
  if (lzma_ != nullptr) {
    auto* stream = static_cast<lzma_stream*>(lzma_);
    lzma_end(stream);
    delete stream;
  }
  if (file_ != nullptr) std::fclose(file_);
}

absl::Status LineReader::Fill() {
  // Drop consumed text first so the buffer stays about one chunk.
  buffer_.erase(0, pos_);
  pos_ = 0;
  if (lzma_ == nullptr) {
    const size_t old = buffer_.size();
    buffer_.resize(old + kChunk);
    const size_t got = std::fread(buffer_.data() + old, 1, kChunk, file_);
    buffer_.resize(old + got);
    if (got == 0) {
      if (std::ferror(file_) != 0)
        return absl::DataLossError(absl::StrCat(name_, ": read error"));
      eof_ = true;
    }
    return absl::OkStatus();
  }
  auto* stream = static_cast<lzma_stream*>(lzma_);
  if (stream->avail_in == 0 && !input_done_) {
    input_.resize(kChunk);
    const size_t got = std::fread(input_.data(), 1, kChunk, file_);
    input_.resize(got);
    if (got == 0) input_done_ = true;
    stream->next_in = reinterpret_cast<const uint8_t*>(input_.data());
    stream->avail_in = got;
  }
  const size_t old = buffer_.size();
  buffer_.resize(old + kChunk);
  stream->next_out = reinterpret_cast<uint8_t*>(buffer_.data() + old);
  stream->avail_out = kChunk;
  const lzma_ret ret = lzma_code(stream, input_done_ ? LZMA_FINISH : LZMA_RUN);
  buffer_.resize(old + kChunk - stream->avail_out);
  if (ret == LZMA_STREAM_END) {
    eof_ = true;
  } else if (ret != LZMA_OK && ret != LZMA_BUF_ERROR) {
    return absl::DataLossError(
        absl::StrCat(name_, ": corrupt xz data (lzma error ", ret, ")"));
  } else if (ret == LZMA_BUF_ERROR && input_done_) {
    return absl::DataLossError(absl::StrCat(name_, ": truncated xz data"));
  }
  return absl::OkStatus();
}

absl::StatusOr<bool> LineReader::Next(absl::string_view& line) {
  if ((line_number_ & 0xFFFF) == 0xFFFF && should_stop_ && should_stop_()) {
    return absl::CancelledError(absl::StrCat("stopped while reading ", name_));
  }
  size_t scanned = pos_;  // bytes before this hold no newline: never scanned twice
  while (true) {
    const size_t nl = buffer_.find('\n', scanned);
    const size_t end = nl != std::string::npos ? nl : buffer_.size();
    if (end - pos_ > kMaxLineBytes) {
      return absl::InvalidArgumentError(
          absl::StrCat(name_, ":", line_number_ + 1, ": the line is longer than ",
                       kMaxLineBytes, " bytes (no format here has such lines)"));
    }
    if (nl != std::string::npos) {
      line = absl::string_view(buffer_).substr(pos_, nl - pos_);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      pos_ = nl + 1;
      ++line_number_;
      return true;
    }
    if (eof_) {
      if (pos_ >= buffer_.size()) return false;
      line = absl::string_view(buffer_).substr(pos_);
      pos_ = buffer_.size();
      ++line_number_;
      return true;
    }
    const size_t consumed = pos_;
    if (absl::Status s = Fill(); !s.ok()) return s;
    scanned = end - consumed;  // Fill dropped the consumed bytes: positions moved down
  }
}

}  // namespace opportune::mdp
