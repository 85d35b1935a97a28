# pipelines/transfer.py: trained policies on every vessel and path kind, zero-shot and fine-tuned.
# The schema is vessel_env.study.transfer.TransferConfig (typed; unknown keys and bad values fail).
#   python pipelines/transfer.py 'runs=[outputs/train/<run>]' finetune_iterations=5
defaults:
  - transfer_schema
  - _self_

hydra:
  help:
    app_name: transfer
    header: |-
      Trained runs evaluated on each "<vessel>:<path>" target (mariner|container|tanker : line|curved)
      beside that vessel's LOS, zero-shot and after fine-tuning (train.init_from).
        python pipelines/transfer.py 'runs=[outputs/train/<run>]'
    footer: "Every value is checked before anything runs; see README.md."
    template: |-
      ${hydra.help.header}

      == Config (override any key: foo.bar=value) ==
      $CONFIG
      ${hydra.help.footer}
  run:
    dir: outputs/transfer/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
