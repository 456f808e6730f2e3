// Status and Expected<T>: the error type at every boundary of taxel (I/O, parsing, validation,
// planning, execution). Nothing in the public API throws; internal invariants use assert.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace taxel {

class Status {
 public:
  Status() = default;  // ok
  static Status Ok() { return Status(); }
  static Status Error(std::string message) { return Status(std::move(message)); }

  bool ok() const { return !failed_; }
  const std::string& message() const { return message_; }

  // Prefixes the message with where the error happened ("model.pbtxt: layer 'conv1': ...").
  Status WithContext(const std::string& where) const {
    if (ok()) return *this;
    return Status(where + ": " + message_);
  }

 private:
  explicit Status(std::string message) : failed_(true), message_(std::move(message)) {}
  bool failed_ = false;
  std::string message_;
};

template <class T>
class Expected {
 public:
  Expected(T value) : storage_(std::move(value)) {}  // NOLINT: implicit by design
  Expected(Status error) : storage_(std::move(error)) {  // NOLINT: implicit by design
    assert(!std::get<Status>(storage_).ok() && "Expected built from an ok Status");
  }

  bool ok() const { return std::holds_alternative<T>(storage_); }
  explicit operator bool() const { return ok(); }

  const Status& status() const {
    static const Status kOk;
    return ok() ? kOk : std::get<Status>(storage_);
  }
  T& value() & {
    assert(ok());
    return std::get<T>(storage_);
  }
  const T& value() const& {
    assert(ok());
    return std::get<T>(storage_);
  }
  T&& value() && {
    assert(ok());
    return std::get<T>(std::move(storage_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status> storage_;
};

}  // namespace taxel

#define TAXEL_RETURN_IF_ERROR(expr)          \
  do {                                       \
    ::taxel::Status taxel_status_ = (expr);  \
    if (!taxel_status_.ok()) return taxel_status_; \
  } while (0)

#define TAXEL_CONCAT_INNER(a, b) a##b
#define TAXEL_CONCAT(a, b) TAXEL_CONCAT_INNER(a, b)
#define TAXEL_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                \
  if (!tmp.ok()) return tmp.status();               \
  lhs = std::move(tmp).value()
#define TAXEL_ASSIGN_OR_RETURN(lhs, expr) \
  TAXEL_ASSIGN_OR_RETURN_IMPL(TAXEL_CONCAT(taxel_expected_, __LINE__), lhs, expr)
