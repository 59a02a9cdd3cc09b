#include "apps/policies.h"

#include "baselines/bc.h"
#include "baselines/bc_rnn.h"
#include "baselines/diffusion.h"
#include "baselines/ibc.h"
#include "baselines/residual.h"
#include "policy/difftop_policy.h"

namespace difftop {
namespace {

PolicyRegistry MakePolicies() {
  PolicyRegistry r;
  r.Add(Entry<BcPolicy>({.summary = "behaviour cloning: encoder + MLP head -> action chunk, MSE (baselines/bc.h)",
                         .default_config = "baselines/configs/bc.yaml",
                         .can_be_base = true}));
  r.Add(Entry<BcRnnPolicy>({.summary = "BC-RNN (robomimic): per-frame encoder + GRU over seq_len steps -> action, "
                                       "MSE or GMM (baselines/bc_rnn.h)",
                            .default_config = "baselines/configs/bc_rnn.yaml",
                            .can_be_base = true}));
  r.Add(Entry<ResidualPolicy>({.summary = "residual: frozen base (--base) + zero-initialized MLP delta, clip(base + "
                                          "scale delta) (baselines/residual.h)",
                               .default_config = "baselines/configs/residual.yaml"}));
  r.Add(Entry<DiffusionPolicy>({.summary = "Diffusion Policy: DDPM over an action chunk, DDIM sampling, EMA weights "
                                           "(baselines/diffusion.h)",
                                .default_config = "baselines/configs/diffusion.yaml",
                                .can_be_base = true}));
  r.Add(Entry<IbcPolicy>({.summary = "Implicit BC: energy network, InfoNCE, DFO or Langevin inference; --base seeds "
                                     "the population (IBC+X) (baselines/ibc.h)",
                          .default_config = "baselines/configs/ibc.yaml"}));
  r.Add(Entry<DiffTopPolicy>({.summary = "DiffTOP: differentiable trajectory optimization over a learned latent "
                                         "model (policy/difftop_policy.h)",
                              .default_config = "policy/configs/difftop.yaml"}));
  return r;
}

}  // namespace

const PolicyRegistry& Policies() {
  static const PolicyRegistry registry = MakePolicies();
  return registry;
}

}  // namespace difftop
