# --help of the scripts (scripts/train.py, benchmark.py, nl2exec.py, sim3d.py): the script's own config
# groups with their options (dualgraph.experiments.config_groups.SCRIPT_GROUPS), not every directory of
# configs/; each script registers the resolver. Chosen with `override hydra/help: groups` in its config.
app_name: ${hydra.job.name}
header: ${hydra.help.app_name}.py is powered by Hydra.
footer: |-
  Powered by Hydra (https://hydra.cc)
  Use --hydra-help to view Hydra specific help
template: |-
  ${hydra.help.header}

  == Configuration groups of ${hydra.help.app_name}.py ==
  Compose your configuration from those groups (group=option)

  ${dualgraph_groups:${hydra.help.app_name}}

  == Config ==
  Override anything in the config (foo.bar=value)

  $CONFIG

  ${hydra.help.footer}
