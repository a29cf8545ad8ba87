<!-- The literature's double pole with velocities (docs/benchmark.md): NEAT's pole2
     protocol (balanced steps from θ1 = 0.07 rad, solved at 100,000 steps),
     a continuous force F = 10 N · clip(4 · (y0 − y1)/2, ±1) (forcegain = 4). The thesis's dpv.xml
     network with 15 hidden neurons instead of 10, its mutation, initial 2σ² = 0.08; factored
     sampling with Boltzmann selection (beta = 1.25) on the z-scored fitness, 24 networks. -->
<controller epochs='1000'>
  <doublepolesystem time='100000'
                    polelength='1'
                    nonmarkov='false'
                    stopifoptimal='true'
                    protocol='literature'
                    force='continuous'
                    forcegain='4'/>
  <senmp configs='24'
         selection='boltzmann'
         beta='1.25'
         offsetradius='0'
         offsetsigma='0.080'
         normalizephase='true'
         normalizefeedback='false'
         normalizetau='false'
         resetactionpotential='true'
         locksigma='false'
         enablenodeoutputlog='false'
         enablenodeactionpotentiallog='false'>
    <neuralnetwork format='1' biasnodes='1'>
      <layer id='0' size='6' type='input' function='linear' time='0'/>
      <layer id='1' size='15' function='tanh' time='2'/>
      <layer id='2' size='2' type='output' function='tanh' time='4'/>
      <connection from='0' to='1,2' function='forward,recurrent'
                  time='1,5'/>
      <connection from='1' to='2' function='forward,recurrent'
                  time='3,5'/>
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
