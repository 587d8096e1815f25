// Pinocchio C++ crba + nonLinearEffects on a free-flyer model (gravity off), timed in a C++ loop:
// the peer of the generated spatial D+h (benchmarks/spatial.py).
// The model is built from the URDF by Pinocchio's Python bindings and saved with
// Model.saveToBinary (the pin wheel ships no urdfdom headers for the C++ URDF parser).
// usage: pinocchio_crba_nle MODEL.bin CALLS REPEATS -> prints the median ns per (crba + nle) call
// and a checksum.  q[7] grows by 1e-9 per call, as in SpatialKernelSet.bench_mass_bias.
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char **argv)
{
    if (argc != 4) {
        std::fprintf(stderr, "usage: %s MODEL.bin CALLS REPEATS\n", argv[0]);
        return 2;
    }
    pinocchio::Model model;
    model.loadFromBinary(argv[1]);
    model.gravity.setZero();
    pinocchio::Data data(model);
    const long calls = std::atol(argv[2]);
    const int repeats = std::atoi(argv[3]);
    Eigen::VectorXd q = pinocchio::neutral(model);
    Eigen::VectorXd v = Eigen::VectorXd::Zero(model.nv);
    for (int i = 0; i < model.nv; ++i) v[i] = 0.1 * (i + 1) * ((i % 2) ? -1.0 : 1.0);
    for (int i = 7; i < model.nq; ++i) q[i] = 0.3 * (i - 6);
    double acc = 0.0;
    std::vector<double> ns;
    for (int r = 0; r < repeats; ++r) {
        auto t0 = std::chrono::steady_clock::now();
        for (long k = 0; k < calls; ++k) {
            q[7] += 1e-9;
            pinocchio::crba(model, data, q);
            pinocchio::nonLinearEffects(model, data, q, v);
            acc += data.M(model.nv - 1, model.nv - 1) + data.nle[model.nv - 1];
        }
        auto t1 = std::chrono::steady_clock::now();
        ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / calls);
    }
    std::sort(ns.begin(), ns.end());
    std::printf("%.3f %.17g\n", ns[ns.size() / 2], acc);
    return 0;
}
