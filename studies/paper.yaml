# Every figure of the paper: runs the four figure families together (tasks they share,
# such as the least-effort poses, run once) and writes results/ (one folder per family,
# the shared task store in results/tasks, comparison.md with the paper's numbers).
#   balance-opt study studies/paper.yaml            (about 1 min on 2 cores)
suite: paper
description: All figures of Giftthaler & Byl (Figs. 4a-f, 5, 6, 7a-b).
studies: [fig4.yaml, fig5.yaml, fig6.yaml, fig7.yaml, maps.yaml]
out: results
