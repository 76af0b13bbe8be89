#include "tests/support/lasso.h"

#include <functional>

#include "absl/strings/str_cat.h"

namespace opportune::testing {
namespace {

// Truth value of every subformula at every lasso position.
class LassoEvaluator {
 public:
  LassoEvaluator(const TFormula& f, const Lasso& w) : f_(f) {
    for (Letter l : w.stem) word_.push_back(l);
    for (Letter l : w.loop) word_.push_back(l);
    loop_start_ = w.stem.size();
  }

  std::vector<bool> Eval(int node) {
    const TNode& n = f_.nodes[node];
    const size_t len = word_.size();
    std::vector<bool> out(len);
    auto succ = [&](size_t i) { return i + 1 < len ? i + 1 : loop_start_; };
    switch (n.kind) {
      case TKind::kTrue:
      case TKind::kFalse:
        out.assign(len, n.kind == TKind::kTrue);
        return out;
      case TKind::kProp:
        for (size_t i = 0; i < len; ++i) out[i] = (word_[i] >> n.prop) & 1;
        return out;
      case TKind::kNot: {
        std::vector<bool> a = Eval(n.a);
        for (size_t i = 0; i < len; ++i) out[i] = !a[i];
        return out;
      }
      case TKind::kX: {
        std::vector<bool> a = Eval(n.a);
        for (size_t i = 0; i < len; ++i) out[i] = a[succ(i)];
        return out;
      }
      case TKind::kF:
      case TKind::kG: {
        // F a: least fixpoint of a | X(F a); G a: greatest fixpoint of a & X(G a).
        std::vector<bool> a = Eval(n.a);
        const bool g = n.kind == TKind::kG;
        out.assign(len, g);
        for (bool changed = true; changed;) {
          changed = false;
          for (size_t k = len; k-- > 0;) {
            const bool v = g ? (a[k] && out[succ(k)]) : (a[k] || out[succ(k)]);
            if (v != out[k]) {
              out[k] = v;
              changed = true;
            }
          }
        }
        return out;
      }
      case TKind::kU:
      case TKind::kR: {
        // a U b: lfp of b | (a & X(a U b)); a R b: gfp of b & (a | X(a R b)).
        std::vector<bool> a = Eval(n.a);
        std::vector<bool> b = Eval(n.b);
        const bool r = n.kind == TKind::kR;
        out.assign(len, r);
        for (bool changed = true; changed;) {
          changed = false;
          for (size_t k = len; k-- > 0;) {
            const bool v =
                r ? (b[k] && (a[k] || out[succ(k)])) : (b[k] || (a[k] && out[succ(k)]));
            if (v != out[k]) {
              out[k] = v;
              changed = true;
            }
          }
        }
        return out;
      }
      default: {
        std::vector<bool> a = Eval(n.a);
        std::vector<bool> b = Eval(n.b);
        for (size_t i = 0; i < len; ++i) {
          switch (n.kind) {
            case TKind::kAnd:
              out[i] = a[i] && b[i];
              break;
            case TKind::kOr:
              out[i] = a[i] || b[i];
              break;
            case TKind::kImplies:
              out[i] = !a[i] || b[i];
              break;
            default:  // kEquiv
              out[i] = a[i] == b[i];
              break;
          }
        }
        return out;
      }
    }
  }

 private:
  const TFormula& f_;
  std::vector<Letter> word_;
  size_t loop_start_ = 0;
};

// Precedence levels of the surface grammar, tightest = highest.
int Level(TKind k) {
  switch (k) {
    case TKind::kEquiv:
      return 1;
    case TKind::kImplies:
      return 2;
    case TKind::kOr:
      return 3;
    case TKind::kAnd:
      return 4;
    case TKind::kU:
    case TKind::kR:
      return 5;
    case TKind::kNot:
    case TKind::kX:
    case TKind::kF:
    case TKind::kG:
      return 6;
    default:
      return 7;
  }
}

}  // namespace

bool Satisfies(const TFormula& f, const Lasso& w) {
  return LassoEvaluator(f, w).Eval(f.root)[0];
}

std::string Print(const TFormula& f, const std::vector<std::string>& names, int style) {
  const bool alias = style == 2;
  std::function<std::string(int, int)> go = [&](int node, int min_level) -> std::string {
    const TNode& n = f.nodes[node];
    std::string s;
    const int lvl = Level(n.kind);
    auto bin = [&](const char* op, const char* alt, bool right_assoc, bool assoc) {
      // Left operand of a right-associative operator needs a higher level; for the
      // associative & and | either side may stay at the same level.
      const int left_min = right_assoc ? lvl + 1 : lvl;
      const int right_min = right_assoc ? lvl : (assoc ? lvl : lvl + 1);
      return absl::StrCat(go(n.a, left_min), " ", alias ? alt : op, " ",
                          go(n.b, right_min));
    };
    switch (n.kind) {
      case TKind::kTrue:
        s = alias ? "1" : "true";
        break;
      case TKind::kFalse:
        s = alias ? "0" : "false";
        break;
      case TKind::kProp:
        s = names[n.prop];
        break;
      case TKind::kNot:
        s = absl::StrCat("!", go(n.a, lvl));
        break;
      case TKind::kX:
        s = absl::StrCat("X ", go(n.a, lvl));
        break;
      case TKind::kF:
        s = absl::StrCat("F ", go(n.a, lvl));
        break;
      case TKind::kG:
        s = absl::StrCat("G ", go(n.a, lvl));
        break;
      case TKind::kAnd:
        s = bin("&", "&&", false, true);
        break;
      case TKind::kOr:
        s = bin("|", "||", false, true);
        break;
      case TKind::kImplies:
        s = bin("->", "=>", true, false);
        break;
      case TKind::kEquiv:
        s = bin("<->", "<=>", true, false);
        break;
      case TKind::kU:
        s = bin("U", "U", true, false);
        break;
      case TKind::kR:
        s = bin("R", "R", true, false);
        break;
    }
    if (style == 0 ? lvl < 7 : lvl < min_level) return absl::StrCat("(", s, ")");
    return s;
  };
  return go(f.root, 0);
}

Lasso RandomLasso(std::mt19937_64& rng, int num_props, int max_stem, int max_loop) {
  Lasso w;
  std::uniform_int_distribution<Letter> letter(0, (Letter{1} << num_props) - 1);
  const int stem = std::uniform_int_distribution<int>(0, max_stem)(rng);
  const int loop = std::uniform_int_distribution<int>(1, max_loop)(rng);
  for (int i = 0; i < stem; ++i) w.stem.push_back(letter(rng));
  for (int i = 0; i < loop; ++i) w.loop.push_back(letter(rng));
  return w;
}

}  // namespace opportune::testing
