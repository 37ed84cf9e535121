# An information topology for --topology FILE.yaml: each vehicle 1..N (here N = 5)
# and the vehicles it reads, in the order its law reads them (0 is the virtual
# leader). Here every vehicle reads its predecessor, vehicles 3 and 5 also the
# leader, and vehicle 4 its follower too. Every vehicle must reach the leader
# through the vehicles it reads. A run records the graph itself, inline, so its
# bag does not depend on this file.
1: [0]
2: [1]
3: [2, 0]
4: [3, 5]
5: [4, 0]
