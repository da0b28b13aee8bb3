// Tests of the directions: each method's defining property, d = J^T c, float32, grouped batches.
#include <catch2/catch.hpp>

#include "test_util.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "pcrl/directions.hpp"
#include "pcrl/gram.hpp"
#include "pcrl/similarity.hpp"
#include "pcrl/simplex.hpp"

namespace {

using pcrl::test::throws_with;

pcrl::RowMatrixXd random_jacobian(Eigen::Index m, Eigen::Index B, std::mt19937_64& rng, double shared = 0.0) {
  std::normal_distribution<double> n(0.0, 1.0);
  pcrl::RowMatrixXd J(m, B);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index b = 0; b < B; ++b) J(i, b) = n(rng);
  if (shared != 0.0) {
    const Eigen::RowVectorXd common = J.row(0);
    for (Eigen::Index i = 1; i < m; ++i) J.row(i) += shared * common;
  }
  return J;
}

Eigen::VectorXd random_vector(Eigen::Index m, std::mt19937_64& rng, double sd) {
  std::normal_distribution<double> n(0.0, sd);
  Eigen::VectorXd v(m);
  for (Eigen::Index i = 0; i < m; ++i) v[i] = n(rng);
  return v;
}

// The smallest inner product of d with the shifted points h_i = g_i + s, against ||d||^2:
// at a min-norm point d of conv{h_i}, h_i . d >= ||d||^2 for every i.
double min_norm_certificate(const pcrl::RowMatrixXd& J, const Eigen::VectorXd& shift, const Eigen::VectorXd& d) {
  const Eigen::VectorXd hd = J * d + Eigen::VectorXd::Constant(J.rows(), shift.dot(d));
  return hd.minCoeff() - d.squaredNorm();
}

}  // namespace

TEST_CASE("ls: c = p and d = J^T p", "[directions]") {
  std::mt19937_64 rng(1);
  const pcrl::RowMatrixXd J = random_jacobian(3, 50, rng);
  const Eigen::Vector3d p(0.2, 0.3, 0.5);
  const pcrl::Direction r = pcrl::ls_direction(J, p);
  CHECK(r.c == Eigen::VectorXd(p));
  CHECK((r.d - J.transpose() * p).cwiseAbs().maxCoeff() < 1e-14);
}

TEST_CASE("mgda: min-norm point of the hull, a common ascent direction", "[directions]") {
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    const Eigen::Index m = 2 + static_cast<Eigen::Index>(seed % 5);
    const Eigen::Index B = 4 + static_cast<Eigen::Index>(seed % 50);
    const pcrl::RowMatrixXd J = random_jacobian(m, B, rng, seed % 2 ? 1.5 : 0.0);
    const pcrl::Direction r = pcrl::mgda_direction(J);
    CHECK((r.d - J.transpose() * r.c).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(r.c.minCoeff() >= 0.0);
    CHECK(r.c.sum() == Approx(1.0));
    // Every objective improves at least by ||d||^2 along d (when not Pareto-stationary).
    const double scale = (J * J.transpose()).diagonal().maxCoeff();
    CHECK(min_norm_certificate(J, Eigen::VectorXd::Zero(B), r.d) >= -1e-10 * scale);
    if (r.d.squaredNorm() > 1e-8 * scale) CHECK((J * r.d).minCoeff() > 0.0);
  }
}

TEST_CASE("preco: eq. 6-7 optimality; lam = 0 is MGDA", "[directions]") {
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    const Eigen::Index m = 2 + static_cast<Eigen::Index>(seed % 5);
    const Eigen::Index B = 4 + static_cast<Eigen::Index>(seed % 60);
    const pcrl::RowMatrixXd J = random_jacobian(m, B, rng, 1.0);
    const Eigen::VectorXd p = pcrl::sample_preferences(1, m, seed).row(0).transpose();
    const Eigen::VectorXd v = random_vector(m, rng, 3.0);
    const double lam = 0.1 * static_cast<double>(seed % 30);
    const pcrl::Direction r = pcrl::preco_direction(J, p, lam, v);
    const Eigen::VectorXd u = pcrl::psi_grad(p, v);
    const Eigen::VectorXd w = r.c - lam * u;
    CHECK(w.minCoeff() >= 0.0);
    CHECK(w.sum() == Approx(1.0));
    CHECK((r.d - J.transpose() * r.c).cwiseAbs().maxCoeff() < 1e-11 * (1.0 + r.c.cwiseAbs().sum()));
    // d is the min-norm point of conv{g_i + lam g_s}.
    const Eigen::VectorXd gs = J.transpose() * u;
    const double scale = (J * J.transpose()).diagonal().maxCoeff() + lam * lam * gs.squaredNorm();
    CHECK(min_norm_certificate(J, lam * gs, r.d) >= -1e-10 * scale);
    // lam = 0 equals MGDA exactly.
    const pcrl::Direction r0 = pcrl::preco_direction(J, p, 0.0, v);
    const pcrl::Direction mg = pcrl::mgda_direction(J);
    CHECK(r0.c == mg.c);
    CHECK(r0.d == mg.d);
  }
}

TEST_CASE("eta > 0: preco, epo and cagrad use the eq. 38 similarity gradient psi_prime_grad", "[directions]") {
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed + 1000);
    const Eigen::Index m = 2 + static_cast<Eigen::Index>(seed % 5);
    const pcrl::RowMatrixXd J = random_jacobian(m, 40, rng, 1.0);
    const Eigen::VectorXd p = pcrl::sample_preferences(1, m, seed + 3).row(0).transpose();
    const Eigen::VectorXd v = random_vector(m, rng, 3.0).cwiseAbs();
    const double eta = 0.05 + 0.1 * static_cast<double>(seed % 4);
    pcrl::DirectionParams params;
    params.lam = 0.5 + 0.25 * static_cast<double>(seed % 8);
    params.eta = eta;
    const Eigen::VectorXd u = pcrl::psi_prime_grad(p, v, eta);
    // The eq. 38 gradient is a convex weight, so lam u has at most lam in l1 whatever v / p is.
    CHECK(u.minCoeff() >= 0.0);
    CHECK(u.sum() == Approx(1.0));
    // preco: the min-norm point of conv{g_i + lam J^T u}, with c = w* + lam u.
    const pcrl::Direction r = pcrl::direction(pcrl::Method::preco, J, p, v, params);
    const Eigen::VectorXd w = r.c - params.lam * u;
    CHECK(w.minCoeff() >= -1e-15);
    CHECK(w.sum() == Approx(1.0));
    const Eigen::VectorXd gs = J.transpose() * u;
    const double scale = (J * J.transpose()).diagonal().maxCoeff() * (1.0 + params.lam) * (1.0 + params.lam);
    CHECK(min_norm_certificate(J, params.lam * gs, r.d) >= -1e-10 * scale);
    // The eta = 0 default is eq. 44, and the two differ unless v is on the ray along p.
    pcrl::DirectionParams psi = params;
    psi.eta = 0.0;
    const pcrl::Direction r44 = pcrl::direction(pcrl::Method::preco, J, p, v, psi);
    const pcrl::Direction ref44 = pcrl::preco_direction(J, p, params.lam, v);
    CHECK(r44.c == ref44.c);
    CHECK((r44.c - r.c).cwiseAbs().maxCoeff() > 1e-6);
    // epo's first mode is c = u; cagrad's ball is centred at J^T u.
    pcrl::DirectionParams epo = params;
    epo.eps = 0.0;
    if (pcrl::cosine_similarity(p, v) < 1.0) CHECK(pcrl::direction(pcrl::Method::epo, J, p, v, epo).c == u);
    pcrl::DirectionParams cag = params;
    cag.c = 0.4;
    const pcrl::Direction rc = pcrl::direction(pcrl::Method::cagrad, J, p, v, cag);
    CHECK((rc.d - gs).norm() <= 0.4 * gs.norm() * (1.0 + 1e-9) + 1e-12);
  }
  std::mt19937_64 rng(3);
  const pcrl::RowMatrixXd J = random_jacobian(3, 10, rng);
  pcrl::DirectionParams bad;
  bad.eta = -0.1;
  const Eigen::Vector3d p(0.2, 0.3, 0.5), v(1, 2, 3);
  CHECK(throws_with([&] { pcrl::direction(pcrl::Method::preco, J, p, v, bad); }, "eta: expected"));
  bad.eta = NAN;
  CHECK(throws_with([&] { pcrl::direction(pcrl::Method::cagrad, J, p, v, bad); }, "eta: expected"));
  // Methods that do not read v ignore eta.
  CHECK_NOTHROW(pcrl::direction(pcrl::Method::ls, J, p, v, bad));
}

TEST_CASE("sdmgrad: eq. 14-15 with the LS gradient", "[directions]") {
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    const Eigen::Index m = 2 + static_cast<Eigen::Index>(seed % 5);
    const pcrl::RowMatrixXd J = random_jacobian(m, 30, rng, 0.5);
    const Eigen::VectorXd p = pcrl::sample_preferences(1, m, seed + 7).row(0).transpose();
    const double lam = 0.2 * static_cast<double>(seed % 10);
    const pcrl::Direction r = pcrl::sdmgrad_direction(J, p, lam);
    const Eigen::VectorXd w = r.c - lam * p;
    CHECK(w.minCoeff() >= -1e-15);
    CHECK(w.sum() == Approx(1.0));
    const Eigen::VectorXd gls = J.transpose() * p;
    const double scale = (J * J.transpose()).diagonal().maxCoeff() * (1.0 + lam) * (1.0 + lam);
    CHECK(min_norm_certificate(J, lam * gls, r.d) >= -1e-10 * scale);
  }
}

TEST_CASE("epo: similarity gradient until aligned, then MGDA", "[directions]") {
  std::mt19937_64 rng(5);
  const pcrl::RowMatrixXd J = random_jacobian(3, 40, rng);
  const Eigen::Vector3d p(0.2, 0.3, 0.5);
  // Misaligned v: c = psi_grad(p, v).
  const Eigen::Vector3d v(3.0, 1.0, 0.2);
  const pcrl::Direction far = pcrl::epo_direction(J, p, v, 1e-4);
  CHECK((far.c - pcrl::psi_grad(p, v)).cwiseAbs().maxCoeff() == 0.0);
  CHECK((far.d - J.transpose() * far.c).cwiseAbs().maxCoeff() < 1e-13);
  // Aligned v (CS = 1): the MGDA direction.
  const pcrl::Direction near = pcrl::epo_direction(J, p, 2.0 * p, 1e-4);
  CHECK(near.c == pcrl::mgda_direction(J).c);
  // The threshold is on 1 - CS: a loose eps switches to MGDA earlier.
  const double gap = 1.0 - pcrl::cosine_similarity(p, v);
  CHECK(pcrl::epo_direction(J, p, v, gap * 1.01).c == pcrl::mgda_direction(J).c);
  CHECK(pcrl::epo_direction(J, p, v, gap * 0.99).c == pcrl::psi_grad(p, v));
}

TEST_CASE("cagrad: feasible and optimal by strong duality (eq. 19)", "[directions]") {
  for (std::uint64_t seed = 0; seed < 150; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    const Eigen::Index m = 2 + static_cast<Eigen::Index>(seed % 5);
    const pcrl::RowMatrixXd J = random_jacobian(m, 25, rng, seed % 2 ? 1.0 : 0.0);
    const Eigen::VectorXd p = pcrl::sample_preferences(1, m, seed + 3).row(0).transpose();
    const Eigen::VectorXd v = random_vector(m, rng, 2.0);
    const double cb = 0.1 + 0.08 * static_cast<double>(seed % 10);
    const pcrl::Direction r = pcrl::cagrad_direction(J, p, v, cb);
    const Eigen::VectorXd gs = J.transpose() * pcrl::psi_grad(p, v);
    const double radius = cb * gs.norm();
    // Feasible: inside the ball around g_s.
    CHECK((r.d - gs).norm() <= radius * (1.0 + 1e-9) + 1e-12);
    // Primal value min_i g_i.d equals the dual value min_w g_w.g_s + radius ||g_w|| at the
    // returned weights: any feasible d and any w satisfy primal <= dual, so equality proves both optimal.
    const Eigen::VectorXd w = (r.c - pcrl::psi_grad(p, v)) / ((r.c - pcrl::psi_grad(p, v)).sum());
    const double primal = (J * r.d).minCoeff();
    const Eigen::VectorXd gw = J.transpose() * w;
    const double dual = gw.dot(gs) + radius * gw.norm();
    const double scale = (J * J.transpose()).diagonal().maxCoeff() * (1.0 + gs.norm());
    CHECK(w.minCoeff() >= -1e-12);
    CHECK(std::abs(primal - dual) <= 1e-8 * scale);
  }
  // c = 0 gives d = g_s; v on the ray gives g_s = 0 and d = 0.
  std::mt19937_64 rng(77);
  const pcrl::RowMatrixXd J = random_jacobian(3, 10, rng);
  const Eigen::Vector3d p(0.2, 0.3, 0.5), v(1.0, -1.0, 2.0);
  CHECK(pcrl::cagrad_direction(J, p, v, 0.0).c == pcrl::psi_grad(p, v));
  CHECK(pcrl::cagrad_direction(J, p, 3.0 * p, 0.5).d.cwiseAbs().maxCoeff() < 1e-14);
}

TEST_CASE("direction_coeffs from G equals the full direction's coefficients", "[directions]") {
  std::mt19937_64 rng(9);
  const pcrl::RowMatrixXd J = random_jacobian(4, 100, rng, 1.0);
  const pcrl::RowMatrixXd G = pcrl::gram(J);
  const Eigen::VectorXd p = pcrl::sample_preferences(1, 4, 2).row(0).transpose();
  const Eigen::VectorXd v = random_vector(4, rng, 1.0);
  for (pcrl::Method method : {pcrl::Method::preco, pcrl::Method::ls, pcrl::Method::mgda, pcrl::Method::sdmgrad,
                              pcrl::Method::epo, pcrl::Method::cagrad}) {
    CAPTURE(pcrl::method_name(method));
    Eigen::VectorXd c(4);
    pcrl::direction_coeffs(method, G, p, v, pcrl::DirectionParams(), c);
    const pcrl::Direction r = pcrl::direction(method, J, p, v);
    CHECK(c == r.c);
    CHECK(pcrl::method_from_name(pcrl::method_name(method)) == method);
  }
}

TEST_CASE("float32 Jacobians give float32 directions close to the float64 ones", "[directions]") {
  std::mt19937_64 rng(10);
  const pcrl::RowMatrixXd J = random_jacobian(3, 3000, rng, 1.0);
  const pcrl::RowMatrixXf Jf = J.cast<float>();
  const Eigen::Vector3d p(0.3, 0.3, 0.4), v(1.0, 2.0, 3.0);
  for (pcrl::Method method : {pcrl::Method::preco, pcrl::Method::ls, pcrl::Method::mgda, pcrl::Method::sdmgrad,
                              pcrl::Method::epo, pcrl::Method::cagrad}) {
    CAPTURE(pcrl::method_name(method));
    Eigen::VectorXf df(3000);
    Eigen::VectorXd cf(3);
    pcrl::direction(method, Jf, p, v, pcrl::DirectionParams(), df, cf);
    // Against the float64 direction of the same float-rounded J.
    const pcrl::Direction r = pcrl::direction(method, pcrl::RowMatrixXd(Jf.cast<double>()), p, v);
    CHECK((cf - r.c).cwiseAbs().maxCoeff() < 1e-9 * (1.0 + r.c.cwiseAbs().maxCoeff()));
    CHECK((df.cast<double>() - r.d).cwiseAbs().maxCoeff() < 1e-5 * (1.0 + r.d.cwiseAbs().maxCoeff()));
  }
}

TEST_CASE("group_directions equals per-group calls (serial and threaded)", "[directions]") {
  for (Eigen::Index B : {37, 400, 120000, 2900000}) {
    for (bool sorted : {true, false}) {
      CAPTURE(B, sorted);
      std::mt19937_64 rng(static_cast<std::uint64_t>(B) + sorted);
      const Eigen::Index m = 3, ng = 5;
      const pcrl::RowMatrixXd J = random_jacobian(m, B, rng, 0.7);
      Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> groups(B);
      std::uniform_int_distribution<int> pick(0, static_cast<int>(ng) - 2);  // group ng - 1 stays empty
      for (Eigen::Index b = 0; b < B; ++b) groups[b] = sorted ? (b * (ng - 1)) / B : pick(rng);
      const pcrl::RowMatrixXd P = pcrl::sample_preferences(ng, m, 3);
      pcrl::RowMatrixXd V(ng, m);
      for (Eigen::Index g = 0; g < ng; ++g) V.row(g) = random_vector(m, rng, 2.0).transpose();
      // Groups 0 and 2 have their value on their preference's ray: EPO takes its MGDA branch there.
      for (Eigen::Index g = 0; g < ng - 1; g += 2) V.row(g) = 1.5 * P.row(g);
      const pcrl::RowMatrixXd J0 = J;
      for (pcrl::Method method : {pcrl::Method::preco, pcrl::Method::ls, pcrl::Method::mgda, pcrl::Method::sdmgrad,
                                  pcrl::Method::epo, pcrl::Method::cagrad}) {
        CAPTURE(pcrl::method_name(method));
        const pcrl::GroupDirections out = pcrl::group_directions(method, J, groups, P, V);
        for (Eigen::Index g = 0; g < ng - 1; ++g) {
          // The group's columns as their own Jacobian.
          std::vector<Eigen::Index> cols;
          for (Eigen::Index b = 0; b < B; ++b)
            if (groups[b] == g) cols.push_back(b);
          pcrl::RowMatrixXd Jg(m, static_cast<Eigen::Index>(cols.size()));
          for (size_t k = 0; k < cols.size(); ++k) Jg.col(static_cast<Eigen::Index>(k)) = J.col(cols[k]);
          const pcrl::Direction r = pcrl::direction(method, Jg, P.row(g).transpose(), V.row(g).transpose());
          if (method == pcrl::Method::epo) {
            // Both branches occur: the MGDA weights for the aligned groups, the similarity gradient elsewhere.
            const Eigen::VectorXd branch =
                g % 2 == 0 ? pcrl::mgda_direction(Jg).c : pcrl::psi_grad(P.row(g).transpose(), V.row(g).transpose());
            CHECK((r.c - branch).cwiseAbs().maxCoeff() == 0.0);
          }
          const double cs = 1.0 + r.c.cwiseAbs().maxCoeff();
          CHECK((out.C.row(g).transpose() - r.c).cwiseAbs().maxCoeff() <= 1e-12 * cs);
          double worst = 0.0;
          for (size_t k = 0; k < cols.size(); ++k) {
            const double ref = r.d[static_cast<Eigen::Index>(k)];
            worst = std::max(worst, std::abs(out.d[cols[k]] - ref) / (cs * (1.0 + std::abs(ref))));
          }
          CHECK(worst <= 1e-12);
        }
        // The empty group gets the coefficients of a zero Jacobian.
        Eigen::VectorXd c0(m);
        pcrl::direction_coeffs(method, pcrl::RowMatrixXd::Zero(m, m), P.row(ng - 1).transpose(),
                               V.row(ng - 1).transpose(), pcrl::DirectionParams(), c0);
        CHECK(out.C.row(ng - 1).transpose() == c0);
      }
      CHECK(J == J0);
      // float32 path matches the float64 path of the rounded J.
      const pcrl::RowMatrixXf Jf = J.cast<float>();
      Eigen::VectorXf df(B);
      pcrl::RowMatrixXd Cf(ng, m);
      pcrl::group_directions(pcrl::Method::preco, Jf, groups, P, V, pcrl::DirectionParams(), df, Cf);
      const pcrl::GroupDirections ref =
          pcrl::group_directions(pcrl::Method::preco, pcrl::RowMatrixXd(Jf.cast<double>()), groups, P, V);
      CHECK((Cf - ref.C).cwiseAbs().maxCoeff() < 1e-10);
      CHECK((df.cast<double>() - ref.d).cwiseAbs().maxCoeff() < 1e-4);
    }
  }
}

TEST_CASE("directions do not mutate their inputs", "[directions]") {
  std::mt19937_64 rng(12);
  const pcrl::RowMatrixXd J = random_jacobian(4, 64, rng);
  Eigen::VectorXd p = pcrl::sample_preferences(1, 4, 1).row(0).transpose();
  Eigen::VectorXd v = random_vector(4, rng, 1.0);
  const pcrl::RowMatrixXd J0 = J;
  const Eigen::VectorXd p0 = p, v0 = v;
  (void)pcrl::preco_direction(J, p, 1.0, v);
  (void)pcrl::sdmgrad_direction(J, p, 1.0);
  (void)pcrl::epo_direction(J, p, v, 1e-4);
  (void)pcrl::cagrad_direction(J, p, v, 0.5);
  CHECK(J == J0);
  CHECK(p == p0);
  CHECK(v == v0);
}

TEST_CASE("directions reject bad input", "[directions]") {
  std::mt19937_64 rng(13);
  pcrl::RowMatrixXd J = random_jacobian(3, 20, rng);
  const Eigen::Vector3d p(0.2, 0.3, 0.5), v(1, 2, 3);
  CHECK(throws_with([&] { pcrl::preco_direction(J, Eigen::Vector3d(0.2, 0.3, 0.6), 1.0, v); }, "p: expected"));
  CHECK(throws_with([&] { pcrl::preco_direction(J, Eigen::Vector2d(0.5, 0.5), 1.0, v); }, "p: expected 3 entries"));
  CHECK(throws_with([&] { pcrl::preco_direction(J, p, -1.0, v); }, "lam: expected"));
  CHECK(throws_with([&] { pcrl::preco_direction(J, p, NAN, v); }, "lam: expected"));
  CHECK(throws_with([&] { pcrl::preco_direction(J, p, 1.0, Eigen::Vector3d(1, NAN, 0)); }, "v: expected finite"));
  CHECK(throws_with([&] { pcrl::preco_direction(J, p, 1.0, Eigen::Vector2d(1, 1)); }, "v: expected 3"));
  CHECK(throws_with([&] { pcrl::sdmgrad_direction(J, p, -0.1); }, "lam: expected"));
  CHECK(throws_with([&] { pcrl::epo_direction(J, p, v, -1.0); }, "eps: expected"));
  CHECK(throws_with([&] { pcrl::cagrad_direction(J, p, v, -0.5); }, "c: expected"));
  CHECK(throws_with([&] { pcrl::mgda_direction(pcrl::RowMatrixXd(1, 4)); }, "J: expected m >= 2"));
  CHECK(throws_with([&] { pcrl::mgda_direction(pcrl::RowMatrixXd(3, 0)); }, "J: expected B >= 1"));
  J(1, 4) = INFINITY;
  CHECK(throws_with([&] { pcrl::ls_direction(J, p); }, "J: expected finite entries, got inf at [1, 4]"));
  J(1, 4) = 0.0;
  CHECK(throws_with([&] { pcrl::method_from_name("adam"); }, "method: expected one of"));
  // Grouped batches.
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> groups = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>::Zero(20);
  const pcrl::RowMatrixXd P = pcrl::sample_preferences(2, 3, 1);
  const pcrl::RowMatrixXd V = pcrl::RowMatrixXd::Ones(2, 3);
  groups[7] = 2;
  CHECK(throws_with([&] { pcrl::group_directions(pcrl::Method::preco, J, groups, P, V); },
                    "groups: expected group ids in [0, 2), got 2 at column 7"));
  groups[7] = -1;
  CHECK(throws_with([&] { pcrl::group_directions(pcrl::Method::ls, J, groups, P, V); }, "got -1 at column 7"));
  groups[7] = 1;
  CHECK(
      throws_with([&] { pcrl::group_directions(pcrl::Method::ls, J, groups.head(19), P, V); }, "groups: expected 20"));
  pcrl::RowMatrixXd Pbad = P;
  Pbad(1, 0) += 0.1;
  CHECK(throws_with([&] { pcrl::group_directions(pcrl::Method::ls, J, groups, Pbad, V); }, "P[1]: expected"));
  pcrl::RowMatrixXd Vbad = V;
  Vbad(0, 2) = NAN;
  CHECK(throws_with([&] { pcrl::group_directions(pcrl::Method::preco, J, groups, P, Vbad); }, "V[0]: expected finite"));
  CHECK(throws_with([&] { pcrl::group_directions(pcrl::Method::preco, J, groups, P, pcrl::RowMatrixXd(0, 0)); },
                    "V: expected a 2 x 3"));
  CHECK_NOTHROW(pcrl::group_directions(pcrl::Method::ls, J, groups, P, pcrl::RowMatrixXd(0, 0)));
}

TEST_CASE("the method registry lists every method once, in the documented order, and names round-trip",
          "[directions][registry]") {
  // The documented order, and one registry entry per Method.
  const std::vector<std::string> expected = {"preco", "ls", "sdmgrad", "epo", "cagrad", "mgda"};
  CHECK(pcrl::method_names() == expected);
  REQUIRE(pcrl::method_registry().size() == expected.size());
  for (pcrl::Method method : {pcrl::Method::preco, pcrl::Method::ls, pcrl::Method::mgda, pcrl::Method::sdmgrad,
                              pcrl::Method::epo, pcrl::Method::cagrad}) {
    int count = 0;
    for (const pcrl::MethodInfo& info : pcrl::method_registry()) count += info.method == method ? 1 : 0;
    CAPTURE(pcrl::method_name(method));
    CHECK(count == 1);
    CHECK(pcrl::method_from_name(pcrl::method_name(method)) == method);
    CHECK(pcrl::method_info(method).method == method);
  }
  // name -> Method -> name, entry by entry.
  for (std::size_t k = 0; k < expected.size(); ++k) {
    const pcrl::Method method = pcrl::method_from_name(expected[k]);
    CHECK(std::string(pcrl::method_name(method)) == expected[k]);
    CHECK(pcrl::method_registry()[k].method == method);
    CHECK(std::string(pcrl::method_info(method).name) == expected[k]);
  }
  // An unknown name lists the registry's names.
  CHECK(throws_with([] { pcrl::method_from_name("adam"); },
                    "method: expected one of \"preco\", \"ls\", \"sdmgrad\", \"epo\", \"cagrad\", \"mgda\", got "
                    "\"adam\""));
  CHECK(throws_with([] { pcrl::method_from_name("PreCo"); }, "got \"PreCo\""));
}

TEST_CASE("the registry says which of p, v, lam, eps, c, eta each method reads", "[directions][registry]") {
  // The facts of the code (check_params and coeffs_unchecked), as the registry states them.
  using V = std::vector<std::string>;
  CHECK(pcrl::method_params(pcrl::Method::preco) == V{"lam", "eta"});
  CHECK(pcrl::method_params(pcrl::Method::ls) == V{});
  CHECK(pcrl::method_params(pcrl::Method::sdmgrad) == V{"lam"});
  CHECK(pcrl::method_params(pcrl::Method::epo) == V{"eps", "eta"});
  CHECK(pcrl::method_params(pcrl::Method::cagrad) == V{"c", "eta"});
  CHECK(pcrl::method_params(pcrl::Method::mgda) == V{});
  // Behaviour agrees: a parameter changes d exactly when the method reads it.
  std::mt19937_64 rng(21);
  const pcrl::RowMatrixXd J = random_jacobian(3, 40, rng, 0.5);
  const Eigen::Vector3d p(0.2, 0.3, 0.5), v(1.0, -0.5, 2.0);
  pcrl::DirectionParams base;
  for (const pcrl::MethodInfo& info : pcrl::method_registry()) {
    CAPTURE(info.name);
    const Eigen::VectorXd d0 = pcrl::direction(info.method, J, p, v, base).d;
    for (pcrl::Param param : {pcrl::Param::lam, pcrl::Param::eps, pcrl::Param::c, pcrl::Param::eta}) {
      CAPTURE(pcrl::param_name(param));
      pcrl::DirectionParams changed = base;
      if (param == pcrl::Param::lam) changed.lam = 0.3;
      if (param == pcrl::Param::eps) changed.eps = 2.5;  // 1 - CS <= 2: always the MGDA mode
      if (param == pcrl::Param::c) changed.c = 0.2;
      if (param == pcrl::Param::eta) changed.eta = 0.2;
      CHECK((pcrl::direction(info.method, J, p, v, changed).d != d0) == info.reads(param));
    }
    // p and v likewise.
    const Eigen::Vector3d p2(0.5, 0.3, 0.2), v2(2.0, 1.0, -1.0);
    CHECK((pcrl::direction(info.method, J, p2, v, base).d != d0) == info.uses_preference);
    CHECK((pcrl::direction(info.method, J, p, v2, base).d != d0) == info.uses_values);
    CHECK(info.uses_values == pcrl::method_uses_values(info.method));
  }
}

TEST_CASE("a p or v the method does not read may be empty, or else has m entries", "[directions][registry]") {
  std::mt19937_64 rng(22);
  const pcrl::RowMatrixXd J = random_jacobian(3, 30, rng);
  const Eigen::Vector3d p(0.2, 0.3, 0.5), v(1.0, 2.0, 3.0);
  const Eigen::VectorXd none;
  Eigen::VectorXd d(30), c(3);
  const pcrl::DirectionParams params;
  CHECK_NOTHROW(pcrl::direction(pcrl::Method::mgda, J, none, none, params, d, c));
  CHECK(d == pcrl::mgda_direction(J).d);
  CHECK_NOTHROW(pcrl::direction(pcrl::Method::ls, J, p, none, params, d, c));
  CHECK(d == pcrl::ls_direction(J, p).d);
  CHECK(throws_with([&] { pcrl::direction(pcrl::Method::ls, J, p, Eigen::Vector2d(1, 2), params, d, c); },
                    "v: expected 3 value estimates"));
  CHECK(throws_with([&] { pcrl::direction(pcrl::Method::mgda, J, Eigen::Vector2d(0.5, 0.5), none, params, d, c); },
                    "p: expected 3 entries"));
  CHECK(throws_with([&] { pcrl::direction(pcrl::Method::preco, J, p, none, params, d, c); },
                    "v: expected 3 value estimates"));
  CHECK(throws_with([&] { pcrl::direction(pcrl::Method::ls, J, none, none, params, d, c); }, "p: expected 3 entries"));
}

TEST_CASE("a transposed J is reported as such, not as a wrong p", "[directions]") {
  std::mt19937_64 rng(23);
  const pcrl::RowMatrixXd J = random_jacobian(3, 10, rng);
  const pcrl::RowMatrixXd Jt = J.transpose();
  const Eigen::Vector3d p(0.2, 0.3, 0.5), v(1.0, 2.0, 3.0);
  const std::string single =
      "J: expected an m x B array with one row per objective (m = 3, the length of p), got 10 x 3; pass J.T";
  for (const pcrl::MethodInfo& info : pcrl::method_registry()) {
    CAPTURE(info.name);
    CHECK(throws_with([&] { pcrl::direction(info.method, Jt, p, v); }, single));
  }
  CHECK(throws_with([&] { pcrl::preco_direction(Jt, p, 1.0, v); }, single));
  // Grouped: m comes from P's columns, and the check comes before the group ids' count.
  const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> groups =
      Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>::Zero(10);
  const pcrl::RowMatrixXd P = p.transpose(), V = v.transpose();
  CHECK(throws_with([&] { pcrl::group_directions(pcrl::Method::preco, Jt, groups, P, V); },
                    "(m = 3, the columns of P), got 10 x 3; pass J.T"));
  // A square J (m = B) is not flagged; nor is a J whose columns differ from m.
  CHECK_NOTHROW(pcrl::direction(pcrl::Method::preco, random_jacobian(3, 3, rng), p, v));
  CHECK(throws_with([&] { pcrl::ls_direction(J, Eigen::Vector4d(0.25, 0.25, 0.25, 0.25)); }, "p: expected 3 entries"));
}
