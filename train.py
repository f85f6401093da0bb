"""``python train.py``: tune a SlipRun runner with PPO and compare it with the paper's grid search
and with CMA-ES. The logic, its settings (``Args``) and its documentation are in
:mod:`agents.train`; ``python train.py --help`` lists every option."""

from agents.train import entry

if __name__ == "__main__":
    entry()
