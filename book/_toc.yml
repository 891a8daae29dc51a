# The femurbook web book's table of contents, in reading order.
# Written by `python -m femurbook book` from the files book/NN-*.md: do not edit by hand.
format: jb-book
root: 00-introduction
parts:
  - caption: Chapters
    chapters:
      - file: 01-bars
      - file: 02-shells
      - file: 03-crane
      - file: 04-femur-model
      - file: 05-mechanostat
      - file: 06-femur-optimisation
      - file: 07-convergence
      - file: 08-loads-and-supports
      - file: 09-beams
      - file: 10-many-femurs
      - file: 11-hip-replacement
  - caption: Appendices
    chapters:
      - file: 90-appendix-elements
      - file: 91-appendix-solvers
  - caption: Back matter
    chapters:
      - file: teachers-guide
      - file: references
