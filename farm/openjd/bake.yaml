# Shading Models over a library of .blend files as an Open Job Description job (the job
# format of AWS Deadline Cloud): one task per .blend file, each running bin/shading-models
# on it, so the farm's own scheduler spreads, retries and logs them. docs/farm.md.
#
#   openjd check farm/openjd/bake.yaml
#   openjd run farm/openjd/bake.yaml \
#       -p ShadingModels=/studio/shading-models/bin/shading-models \
#       -p 'BlendFiles=["/studio/assets/a.blend", "/studio/assets/b.blend"]' \
#       -p Command=bake -p 'Options=--model phong --name Phong' -p Save=yes
#
# The list parameter and `range: "{{RawParam.BlendFiles}}"  # RawParam: paths are mapped per task (BlendFile is a PATH)` need the template's EXPR extension
# (Open Job Description RFCs 0005-0007); openjd-cli 0.8 implements it.
specificationVersion: jobtemplate-2023-09
extensions: [EXPR]
name: "Shading Models {{Param.Command}}"
description: >
  Run one Shading Models command (bake, normals, preview, export) with the same options on
  every .blend file, one task per file. A failed file fails its own task only.
parameterDefinitions:
  - name: ShadingModels
    type: PATH
    objectType: FILE
    dataFlow: NONE
    description: The bin/shading-models launcher of a checkout with its .venv and a built dist/ zip, at a path every worker sees.
  - name: BlendFiles
    type: LIST[PATH]
    description: The .blend files, one task each (absolute paths on storage every worker sees).
  - name: Command
    type: STRING
    allowedValues: [bake, normals, preview, export]
    default: bake
    description: The command run on each file (bin/shading-models --help).
  - name: Options
    type: STRING
    default: "--model phong"
    description: >
      The command's options, split into words at blanks and newlines; quotes keep blanks
      inside a word and nothing is expanded, e.g. "--model phong --target image
      --resolution 1024 --output '//bakes/{blend} {object}.png'" (bin/shading-models COMMAND --help).
  - name: Save
    type: STRING
    allowedValues: ["yes", "no"]
    default: "yes"
    description: Whether each .blend is written back (--save; Blender keeps FILE.blend1).
steps:
  - name: RunOnEachFile
    parameterSpace:
      taskParameterDefinitions:
        - name: BlendFile
          type: PATH
          range: "{{RawParam.BlendFiles}}"  # RawParam: paths are mapped per task (BlendFile is a PATH)
    script:
      embeddedFiles:
        - name: run
          type: TEXT
          runnable: true
          data: |
            #!/usr/bin/env bash
            # One file: LAUNCHER FILE COMMAND OPTIONS… [--save]; its exit code is the task's.
            # The parameters arrive as arguments, never as shell text: quotes, $(…) or
            # backquotes in a file name or in Options are passed on as they are; none runs.
            set -euo pipefail
            launcher=$1 blend=$2 command=$3 save=$4 options=$5
            # Options become words as xargs makes them: blanks and newlines separate words,
            # '…' or "…" keep blanks inside one, a backslash escapes the next character;
            # nothing is expanded and nothing runs (printf only prints each word).
            words=$(mktemp)
            trap 'rm -f -- "$words"' EXIT
            if ! printf '%s' "$options" | xargs -r printf '%s\0' >"$words"; then
                echo "bake.yaml: error: the Options parameter cannot be split into words (a quote without its pair?): $options" >&2
                exit 2
            fi
            mapfile -d '' -t argv <"$words"
            if [[ $save == yes ]]; then argv+=(--save); fi
            rm -f -- "$words"
            trap - EXIT
            exec "$launcher" "$blend" "$command" "${argv[@]}"
      actions:
        onRun:
          command: "{{Task.File.run}}"
          # Each parameter is one argument of the script: Open Job Description passes args
          # to the program as they are, without a shell.
          args:
            - "{{Param.ShadingModels}}"
            - "{{Task.Param.BlendFile}}"
            - "{{Param.Command}}"
            - "{{Param.Save}}"
            - "{{Param.Options}}"
