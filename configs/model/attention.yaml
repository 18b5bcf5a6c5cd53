# The proposed encoder: edge-aware attention + DAG messages, all-node attention.
_target_: dualgraph.nn.policy.PolicyConfig
hidden: 64
rounds: 5
layers: 2
heads: 4
encoder: attention
concentration: 20.0
topology_bias: 0.0   # initial topology logit; 2.0 starts stage 3 keeping ~88 % of candidate links
