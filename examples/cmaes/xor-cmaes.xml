<!-- The thesis's XOR experiment (xor.xml) searched by CMA-ES instead of the neuron
     migration process: the same network, genome and fitness (docs/architecture.md,
     "Adding a search method"). -->
<controller epochs='1000'>
  <xorsystem mseenabled='true'
             enabletau='false'
             enablefeedback='false'
             mse='0.1'
             stopifoptimal='false'
             enablelog='false'/>
  <senmp configs='24'
         offsetradius='0'
         offsetsigma='0.050'
         normalizephase='true'
         normalizefeedback='false'
         normalizetau='false'
         resetactionpotential='true'
         locksigma='false'
         method='cmaes'
         cmasigma='1.0'
         enablenodeoutputlog='false'
         enablenodeactionpotentiallog='false'>
    <neuralnetwork format='1' biasnodes='0'>
      <layer id='0' size='2' type='input' function='linear' time='0'/>
      <layer id='1' size='2' function='threshold' time='2'/>
      <layer id='2' size='1' type='output' function='threshold' time='4'/>
      <connection from='0' to='1' function='forward' time='1'/>
      <connection from='1' to='2' function='forward' time='3'/>
      <interval id='forward' begin='0' end='4' />
      <interval id='recurrent' begin='5' end='5' />
    </neuralnetwork>
  </senmp>
</controller>
