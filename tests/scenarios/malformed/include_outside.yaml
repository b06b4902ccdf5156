# expect: 3:11: include[0]: included file '../../../scenarios/handover.yaml' is outside this file's folder
scenario: an include that leaves the folder
include: [../../../scenarios/handover.yaml]
tree: {succeed: }
