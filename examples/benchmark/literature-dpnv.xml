<!-- The literature's double pole without velocities (docs/benchmark.md): NEAT's pole2
     protocol (damping fitness from θ1 = 0.07 rad, the champion tested for 100,000 steps and 625 starts),
     a continuous force F = 10 N · clip(4 · (y0 − y1)/2, ±1) (forcegain = 4). The thesis's dpnv.xml
     network with 15 hidden neurons instead of 10, its mutation; factored sampling with Boltzmann
     selection (beta = 1) on the z-scored fitness, 48 networks, lambda = 0.004, the ensemble
     drawn afresh when its mean diameter reaches 0.15 (restartdiameter). -->
<controller epochs='1000'>
  <doublepolesystem time='100000'
                    polelength='1'
                    nonmarkov='true'
                    stopifoptimal='true'
                    protocol='literature'
                    force='continuous'
                    forcegain='4'/>
  <senmp configs='48'
         selection='boltzmann'
         beta='1'
         lambda='0.004'
         restartdiameter='0.15'
         offsetradius='0'
         offsetsigma='0.050'
         normalizephase='true'
         normalizefeedback='true'
         normalizetau='false'
         resetactionpotential='true'
         locksigma='false'
         enablenodeoutputlog='false'
         enablenodeactionpotentiallog='false'>
    <neuralnetwork format='1' biasnodes='1'>
      <layer id='0' size='3' type='input' function='linear' time='0'/>
      <layer id='1' size='15' function='tanh' time='2'/>
      <layer id='2' size='2' type='output' function='tanh' time='4'/>
      <connection from='0' to='1,2' function='forward,recurrent'
                  time='1,5' />
      <connection from='1' to='2' function='forward,recurrent'
                  time='3,5' />
      <connection from='0' to='0' function='recurrent'
                  time='5'/>
      <connection from='1' to='1' function='recurrent'
                  time='5'/>
      <connection from='2' to='2' function='recurrent'
                  time='5'/>
      <interval id='forward' begin='0' end='4' />
      <interval id='recurrent' begin='5' end='5' />
    </neuralnetwork>
  </senmp>
</controller>
