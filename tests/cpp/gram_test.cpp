// Tests of the gram concept: G = J J^T (float32 and float64, serial and threaded) and d = J^T c.
#include <catch2/catch.hpp>

#include "test_util.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "pcrl/gram.hpp"

namespace {

using pcrl::test::throws_with;

pcrl::RowMatrixXd random_jacobian(Eigen::Index m, Eigen::Index B, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  pcrl::RowMatrixXd J(m, B);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index b = 0; b < B; ++b) J(i, b) = n(rng);
  return J;
}

// Reference Gram matrix accumulated in long double, entry by entry.
pcrl::RowMatrixXd reference_gram(const pcrl::RowMatrixXd& J) {
  const Eigen::Index m = J.rows();
  pcrl::RowMatrixXd G(m, m);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = 0; j < m; ++j) {
      long double s = 0;
      for (Eigen::Index b = 0; b < J.cols(); ++b) s += static_cast<long double>(J(i, b)) * J(j, b);
      G(i, j) = static_cast<double>(s);
    }
  return G;
}

}  // namespace

TEST_CASE("gram: hand-computed 2 x 3 case", "[gram]") {
  pcrl::RowMatrixXd J(2, 3);
  J << 1, 2, 3, -1, 0, 4;
  const pcrl::RowMatrixXd G = pcrl::gram(J);
  CHECK(G(0, 0) == 14.0);
  CHECK(G(0, 1) == 11.0);
  CHECK(G(1, 0) == 11.0);
  CHECK(G(1, 1) == 17.0);
}

TEST_CASE("gram: agrees with a long-double reference over sizes, serial and threaded", "[gram]") {
  const Eigen::Index sizes[] = {1, 7, 8, 9, 255, 256, 513, 4099, 100003};
  std::uint64_t seed = 0;
  for (Eigen::Index m : {2, 3, 4, 6, 9}) {
    for (Eigen::Index B : sizes) {
      ++seed;
      CAPTURE(m, B, seed);
      const pcrl::RowMatrixXd J = random_jacobian(m, B, seed);
      const pcrl::RowMatrixXd ref = reference_gram(J);
      const pcrl::RowMatrixXd G = pcrl::gram(J);
      const double scale = ref.diagonal().maxCoeff();
      CHECK((G - ref).cwiseAbs().maxCoeff() <= 1e-13 * scale);
      CHECK(G == G.transpose());
      // float32: the same J rounded to float, accumulated in double.
      const pcrl::RowMatrixXf Jf = J.cast<float>();
      const pcrl::RowMatrixXd reff = reference_gram(Jf.cast<double>());
      CHECK((pcrl::gram(Jf) - reff).cwiseAbs().maxCoeff() <= 1e-13 * scale);
    }
  }
}

TEST_CASE("gram and combine_rows: the threaded path agrees with Eigen", "[gram]") {
  // m * B above kGramParallelMinElements, with a ragged last chunk.
  const Eigen::Index B = pcrl::kGramParallelMinElements / 3 + 12345;
  const pcrl::RowMatrixXd J = random_jacobian(3, B, 99);
  const pcrl::RowMatrixXd ref = J * J.transpose();
  const pcrl::RowMatrixXd G = pcrl::gram(J);
  CHECK((G - ref).cwiseAbs().maxCoeff() <= 1e-11 * ref.diagonal().maxCoeff());
  const pcrl::RowMatrixXf Jf = J.cast<float>();
  const pcrl::RowMatrixXd Jfd = Jf.cast<double>();
  CHECK((pcrl::gram(Jf) - Jfd * Jfd.transpose()).cwiseAbs().maxCoeff() <= 1e-11 * ref.diagonal().maxCoeff());
  const Eigen::Vector3d c(0.5, -1.0, 2.0);
  Eigen::VectorXd d(B);
  pcrl::combine_rows(J, c, d);
  CHECK((d - J.transpose() * c).cwiseAbs().maxCoeff() < 1e-13);
  // Chunked partial sums added in chunk order: the same bits on every call, whatever the scheduling.
  for (int t = 0; t < 3; ++t) CHECK(pcrl::gram(J) == G);
}

TEST_CASE("gram and combine_rows: the AVX-512, AVX2 and baseline kernels give the same bits", "[gram]") {
  using pcrl::detail::KernelLevel;
  INFO("kernel level on this CPU: " << static_cast<int>(pcrl::detail::kernel_level()));
  // Every m the register kernels take (2-6) and one beyond; widths around the block and lane edges;
  // strided rows (a block of a wider matrix) so the row stride differs from B.
  std::uint64_t seed = 500;
  for (Eigen::Index m : {2, 3, 4, 5, 6, 7}) {
    for (Eigen::Index B : {1, 7, 8, 9, 335, 337, 511, 512, 513, 1025, 4099, 30011}) {
      ++seed;
      CAPTURE(m, B);
      const pcrl::RowMatrixXd wide = random_jacobian(m, B + 3, seed) * 1e3;
      const Eigen::Ref<const pcrl::RowMatrixXd> J = wide.block(0, 1, m, B);
      const pcrl::RowMatrixXf widef = wide.cast<float>();
      const Eigen::Ref<const pcrl::RowMatrixXf> Jf = widef.block(0, 1, m, B);
      const Eigen::VectorXd c = Eigen::VectorXd::LinSpaced(m, -1.3, 2.1);
      std::vector<pcrl::RowMatrixXd> Gs, Gfs;
      std::vector<Eigen::VectorXd> ds;
      std::vector<Eigen::VectorXf> dfs;
      for (KernelLevel level : {KernelLevel::best, KernelLevel::avx2, KernelLevel::baseline}) {
        pcrl::detail::set_kernel_level(level);
        Gs.push_back(pcrl::gram(J));
        Gfs.push_back(pcrl::gram(Jf));
        ds.emplace_back(B);
        pcrl::combine_rows(J, c, ds.back());
        dfs.emplace_back(B);
        pcrl::combine_rows(Jf, c, dfs.back());
      }
      pcrl::detail::set_kernel_level(KernelLevel::best);
      for (std::size_t k = 1; k < Gs.size(); ++k) {
        CAPTURE(k);
        CHECK(Gs[k] == Gs[0]);
        CHECK(Gfs[k] == Gfs[0]);
        CHECK(ds[k] == ds[0]);
        CHECK(dfs[k] == dfs[0]);
      }
    }
  }
}

TEST_CASE("gram: strided rows (a block of a larger matrix) and an output block", "[gram]") {
  const pcrl::RowMatrixXd big = random_jacobian(5, 300, 42);
  const Eigen::Ref<const pcrl::RowMatrixXd> J = big.block(1, 10, 3, 200);
  pcrl::RowMatrixXd out = pcrl::RowMatrixXd::Constant(5, 5, -7.0);
  pcrl::gram(J, out.block(1, 1, 3, 3));
  const pcrl::RowMatrixXd ref = reference_gram(pcrl::RowMatrixXd(J));
  CHECK((out.block(1, 1, 3, 3) - ref).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(out(0, 0) == -7.0);
  CHECK(out(4, 4) == -7.0);
}

TEST_CASE("combine_rows: d = J^T c for float64 and float32", "[gram]") {
  for (Eigen::Index B : {1, 5, 1024, 1025, 300000}) {
    CAPTURE(B);
    const pcrl::RowMatrixXd J = random_jacobian(4, B, static_cast<std::uint64_t>(B));
    Eigen::Vector4d c(0.3, -1.2, 2.0, 0.0);
    Eigen::VectorXd d(B);
    pcrl::combine_rows(J, c, d);
    const Eigen::VectorXd ref = J.transpose() * c;
    CHECK((d - ref).cwiseAbs().maxCoeff() < 1e-13);
    const pcrl::RowMatrixXf Jf = J.cast<float>();
    Eigen::VectorXf df(B);
    pcrl::combine_rows(Jf, c, df);
    const Eigen::VectorXd reff = Jf.cast<double>().transpose() * c;
    CHECK((df.cast<double>() - reff).cwiseAbs().maxCoeff() < 1e-5);
  }
}

TEST_CASE("gram and combine_rows do not mutate their inputs", "[gram]") {
  const pcrl::RowMatrixXd J = random_jacobian(3, 600, 5);
  const pcrl::RowMatrixXd copy = J;
  const Eigen::Vector3d c(1, 2, 3);
  const Eigen::Vector3d c0 = c;
  (void)pcrl::gram(J);
  Eigen::VectorXd d(600);
  pcrl::combine_rows(J, c, d);
  CHECK(J == copy);
  CHECK(c == c0);
}

TEST_CASE("gram and combine_rows reject bad input", "[gram]") {
  pcrl::RowMatrixXd J = random_jacobian(3, 50, 1);
  CHECK(throws_with([] { pcrl::gram(pcrl::RowMatrixXd(1, 5)); }, "J: expected m >= 2"));
  CHECK(throws_with([] { pcrl::gram(pcrl::RowMatrixXd(3, 0)); }, "J: expected B >= 1"));
  pcrl::RowMatrixXd G(2, 2);
  CHECK(throws_with([&] { pcrl::gram(J, G); }, "G: expected a 3 x 3"));
  J(2, 17) = std::nan("");
  CHECK(throws_with([&] { pcrl::gram(J); }, "J: expected finite entries, got nan at [2, 17]"));
  J(2, 17) = INFINITY;
  CHECK(throws_with([&] { pcrl::gram(J); }, "at [2, 17]"));
  pcrl::RowMatrixXf Jf = random_jacobian(3, 50, 2).cast<float>();
  Jf(0, 3) = -INFINITY;
  CHECK(throws_with([&] { pcrl::gram(Jf); }, "J: expected finite entries, got -inf at [0, 3]"));
  J(2, 17) = 1e200;
  CHECK(throws_with([&] { pcrl::gram(J); }, "overflows"));
  J(2, 17) = 0.0;
  Eigen::VectorXd d(50);
  CHECK(throws_with([&] { pcrl::combine_rows(J, Eigen::Vector2d(1, 1), d); }, "c: expected 3"));
  CHECK(throws_with([&] { pcrl::combine_rows(J, Eigen::Vector3d(1, NAN, 1), d); }, "c: expected finite"));
  Eigen::VectorXd d_short(49);
  CHECK(throws_with([&] { pcrl::combine_rows(J, Eigen::Vector3d(1, 1, 1), d_short); }, "d: expected 50"));
}
